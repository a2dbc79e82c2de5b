"""Recovery from localization failures: augmented MCL and its challenger cloud."""
