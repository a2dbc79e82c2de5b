"""Accuracy of a localization run: against ground truth, and without it."""
