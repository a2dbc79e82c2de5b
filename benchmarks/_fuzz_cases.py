"""The cases of the command-line fuzz (``fuzz_cli.py``): named hostile inputs and mutations."""

from __future__ import annotations

import gzip
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks._fuzz_inputs import (
    Inputs,
    mutate_bytes,
    mutate_log,
    mutate_map,
    mutate_scan_fields,
    scan_fields_mcap,
)

FUZZ_ARGS = ["--particles", "300", "--no-recording", "--no-progress"]


@dataclass
class Case:
    """A named hostile input: files written by ``setup`` into the case folder, then ``args``."""

    name: str
    group: str
    args: list[str]
    setup: Callable[[Path], object] = lambda d: None
    expect: str = "error"  # "error" or "ok"
    env: dict[str, str] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------------
# The listed cases
# ---------------------------------------------------------------------------------------------


def _log_token(inputs: Inputs, kind: str, k: int, value: str) -> Callable[[Path], None]:
    """Return a setup writing the slice with token ``k`` of the first ``kind`` line replaced."""

    def setup(d: Path) -> None:
        lines = list(inputs.log_lines)
        i = next(j for j, ln in enumerate(lines) if ln.startswith(kind))
        t = lines[i].split()
        t[k] = value
        lines[i] = " ".join(t)
        inputs.write_log(d, lines)

    return setup


def listed_cases(inputs: Inputs) -> list[Case]:
    """Return the named hostile cases, each with the outcome it must have."""
    run_log = ["run", "case.log", *FUZZ_ARGS]
    run_mcap = ["run", "case.mcap", *FUZZ_ARGS]
    run_map = ["run", str(inputs.log_path), "--map", "map.yaml", *FUZZ_ARGS]
    cases: list[Case] = []

    def log(name: str, kind: str, k: int, value: str, expect: str = "error") -> None:
        cases.append(Case(name, "course log", run_log, _log_token(inputs, kind, k, value), expect))

    log("range 1e5 cm (a max reading)", "L", 10, "100000", "ok")
    log("range 3e5 cm", "L", 10, "300000", "ok")
    log("range 1e6 cm", "L", 10, "1000000", "ok")
    log("range 1e40 cm (float32 inf)", "L", 10, "1e40", "ok")
    log("timestamp +1e300", "L", -1, "1e300")
    log("timestamp -1e300", "O", -1, "-1e300")
    log("negative first timestamp", "L", -1, "-5")
    log("timestamp 1e10 s", "L", -1, "1e10")
    log("L-line pose 1e300", "L", 1, "1e300")
    log("NaN token", "L", 20, "nan")
    log("negative range", "L", 20, "-3")
    cases.append(
        Case(
            "timestamp 1e300 with --skip-bad-lines",
            "course log",
            ["convert", "case.log", "--skip-bad-lines", "-o", "out.mcap"],
            _log_token(inputs, "L", -1, "1e300"),
            "ok",
        )
    )
    cases.append(
        Case(
            "gzip magic on garbage",
            "course log",
            run_log,
            lambda d: (d / "case.log").write_bytes(b"\x1f\x8b" + b"garbage" * 30),
        )
    )

    def truncated_gz(d: Path) -> None:
        data = gzip.compress(inputs.log_path.read_bytes())
        (d / "case.log.gz").write_bytes(data[: len(data) // 2])

    cases.append(
        Case("truncated .gz", "course log", ["run", "case.log.gz", *FUZZ_ARGS], truncated_gz)
    )
    cases.append(
        Case(
            "empty log",
            "course log",
            ["convert", "case.log", "-o", "out.mcap"],
            lambda d: (d / "case.log").write_text(""),
        )
    )
    cases.append(
        Case(
            "log is a directory",
            "course log",
            ["convert", "case.log", "-o", "o.mcap"],
            lambda d: (d / "case.log").mkdir(),
        )
    )

    def mcap_bytes(name: str, make: Callable[[], bytes], expect: str = "error") -> None:
        cases.append(
            Case(name, "MCAP", run_mcap, lambda d: (d / "case.mcap").write_bytes(make()), expect)
        )

    mcap_bytes("MCAP cut to 8 bytes", lambda: inputs.mcap[:8])
    mcap_bytes("MCAP cut in half", lambda: inputs.mcap[: len(inputs.mcap) // 2])

    def corrupt_zstd() -> bytes:
        data = bytearray(inputs.mcap)
        mid = len(data) // 3
        data[mid : mid + 64] = bytes(64)
        return bytes(data)

    mcap_bytes("corrupt zstd chunk", corrupt_zstd)

    def scan(name: str, change: Callable[[dict[str, Any]], None], expect: str = "error") -> None:
        mcap_bytes(name, lambda: scan_fields_mcap(inputs, change), expect)

    scan("LaserScan with 0 ranges", lambda f: f.update(ranges=[]))
    scan("angle_increment 0", lambda f: f.update(inc=0.0))
    scan("angle_increment NaN", lambda f: f.update(inc=float("nan")))
    scan("range_max NaN", lambda f: f.update(rmax=float("nan")))
    scan("range_max inf", lambda f: f.update(rmax=float("inf")))
    scan("range_max 1e6 m", lambda f: f.update(rmax=1e6))
    scan("ranges length disagrees with angles", lambda f: f.update(ranges=f["ranges"][:-10]))
    bad = [float("nan"), float("inf"), -1.0]
    scan(
        "NaN, inf, -1 readings (max readings)",
        lambda f: f["ranges"].__setitem__(slice(0, 3), bad),
        "ok",
    )

    def ros(
        name: str,
        yaml_change: Callable[[str], str] | None = None,
        pgm: Callable[[bytes], bytes] | None = None,
        expect: str = "error",
    ) -> None:
        def setup(d: Path) -> None:
            y = yaml_change(inputs.map_yaml) if yaml_change else None
            p = pgm(inputs.map_pgm) if pgm else None
            inputs.write_map(d, y, p)

        cases.append(Case(name, "ROS map", run_map, setup, expect))

    def field_value(key: str, value: str) -> Callable[[str], str]:
        def change(text: str) -> str:
            return "\n".join(
                f"{key}: {value}" if ln.startswith(f"{key}:") else ln for ln in text.splitlines()
            )

        return change

    ros("resolution inf", field_value("resolution", "inf"))
    ros("resolution NaN", field_value("resolution", "nan"))
    ros("resolution 1e-300", field_value("resolution", "1e-300"))
    ros("origin NaN", field_value("origin", "[nan, 0.0, 0.0]"))
    ros("occupied_thresh 2.0", field_value("occupied_thresh", "2.0"))
    ros("free_thresh NaN", field_value("free_thresh", "nan"))
    ros("header-only PGM", pgm=lambda b: b"P5\n400 400\n255\n")
    ros("image is a directory", field_value("image", "imgdir"))
    cases[-1].setup = _then(cases[-1].setup, lambda d: (d / "imgdir").mkdir())
    ros("all-occupied map", pgm=lambda b: b[: len(b) - 160000] + bytes(160000))
    ros("all-unknown map", pgm=lambda b: b[: len(b) - 160000] + bytes([205]) * 160000)
    cases.append(
        Case(
            "all-occupied map in convert",
            "ROS map",
            ["convert", str(inputs.log_path), "--map", "map.yaml", "-o", "o.mcap"],
            lambda d: inputs.write_map(d, None, inputs.map_pgm[:-160000] + bytes(160000)),
        )
    )

    def cfg(name: str, text: str, expect: str = "error") -> None:
        args = [
            "run",
            str(inputs.log_path),
            "--config",
            "c.toml",
            "--no-recording",
            "--no-progress",
        ]
        cases.append(Case(name, "config", args, lambda d: (d / "c.toml").write_text(text), expect))

    cfg("occupied_threshold = 2.0", "[filter]\noccupied_threshold = 2.0\n")
    cfg("resample_every_n = 0", "[filter]\nresample_every_n = 0\n")
    cfg("resample_ess_fraction = -1", "[filter]\nresample_ess_fraction = -1.0\n")
    cfg("tempering = inf", "[beam]\ntempering = inf\n")
    cfg("init_max_occupancy = 0", "[filter]\ninit_max_occupancy = 0.0\n")
    cfg("n_particles = 1e9", "[filter]\nn_particles = 1000000000\n")
    run_ok = ["run", str(inputs.log_path), "--particles", "300", "--no-progress"]
    cases.append(
        Case(
            "--particles 1000000000",
            "config",
            [
                "run",
                str(inputs.log_path),
                "--particles",
                "1000000000",
                "--no-recording",
                "--no-progress",
            ],
        )
    )
    cases.append(Case("--seed -1", "config", [*run_ok, "--no-recording", "--seed", "-1"]))
    cases.append(
        Case(
            "MCL_MEMORY_LIMIT_GB=0.1",
            "config",
            [*run_ok, "--no-recording"],
            env={"MCL_MEMORY_LIMIT_GB": "0.1"},
        )
    )

    def with_old(d: Path) -> None:
        (d / "old.rrd").write_text("old recording")
        (d / "tdir").mkdir()

    cases.append(
        Case(
            "--trajectory names a directory",
            "outputs",
            [*run_ok, "-o", "old.rrd", "--trajectory", "tdir"],
            with_old,
        )
    )
    cases.append(
        Case(
            "-o equals --trajectory",
            "outputs",
            [*run_ok, "-o", "same.out", "--trajectory", "same.out"],
        )
    )
    cases.append(
        Case(
            "output below a file",
            "outputs",
            [*run_ok, "--no-recording", "--trajectory", "f.txt/x.tum"],
            lambda d: (d / "f.txt").write_text("a file"),
        )
    )
    cases.append(
        Case(
            "-o is the input log",
            "outputs",
            ["convert", "case.log", "-o", "case.log"],
            lambda d: inputs.write_log(d, inputs.log_lines),
        )
    )
    cases.append(
        Case(
            "valid run, all outputs",
            "outputs",
            [
                *run_ok,
                "-o",
                "r.rrd",
                "--trajectory",
                "t.tum",
                "--mcap-out",
                "m.mcap",
                "--summary-json",
                "s.json",
            ],
            expect="ok",
        )
    )
    return cases


def _then(a: Callable[[Path], object], b: Callable[[Path], object]) -> Callable[[Path], object]:
    def both(d: Path) -> None:
        a(d)
        b(d)

    return both


# ---------------------------------------------------------------------------------------------
# Signals (real processes: the handlers are what is tested)
# ---------------------------------------------------------------------------------------------


def _default_signals() -> None:
    """Restore SIGINT's default in the child (a background shell starts jobs ignoring it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def signal_cases(inputs: Inputs, root: Path) -> list[tuple[str, str, str]]:
    """Send SIGINT / SIGTERM to real ``mcl`` commands mid-run; return (case, outcome, detail)."""
    mcl = str(Path(sys.executable).with_name("mcl"))
    rows = []
    commands = {
        "run": [mcl, "run", "robotdata1", "--no-progress", "-o", "r.rrd", "--trajectory", "t.tum"],
        "convert": [mcl, "convert", "robotdata1", "-o", "c.mcap"],
        "batch": [
            mcl,
            "batch",
            str(inputs.log_path),
            "--seeds",
            "0-11",
            "--particles",
            "2000",
            "-o",
            "res",
            "--no-progress",
        ],
        "calibrate": [mcl, "calibrate", str(inputs.log_path), "-o", "cal.toml"],
    }
    delays = {"run": 6.0, "convert": 0.5, "batch": 8.0, "calibrate": 4.0}
    for name, argv in commands.items():
        for sig in (signal.SIGINT, signal.SIGTERM):
            d = root / f"sig-{name}-{sig.name}"
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir(parents=True)
            tmp = d / "tmp"
            tmp.mkdir()
            for target in ("r.rrd", "t.tum", "c.mcap", "cal.toml"):
                (d / target).write_text("before")
            env = dict(os.environ, TMPDIR=str(tmp))
            p = subprocess.Popen(
                argv, cwd=d, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                preexec_fn=_default_signals,
            )  # fmt: skip
            time.sleep(delays[name])
            p.send_signal(sig)
            try:
                _, err = p.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.communicate()
                rows.append((f"{name} {sig.name}", "hang", ""))
                continue
            text = err.decode(errors="replace")
            changed = [
                t
                for t in ("r.rrd", "t.tum", "c.mcap", "cal.toml")
                if (d / t).read_text(errors="replace") != "before"
            ]
            left = [str(p_.relative_to(d)) for p_ in d.rglob("*") if ".tmp" in p_.name]
            left += [p_.name for p_ in tmp.iterdir() if not p_.name.startswith("mcl-traceback-")]
            if p.returncode == 0:
                kind = "finished before the signal"
            elif "Traceback" in text:
                kind = "traceback"
            elif left or changed:
                kind = "leftover"
            elif p.returncode == 130:
                kind = "interrupted (130)"
            else:
                kind = f"other (rc {p.returncode})"
            last = [ln for ln in text.splitlines() if ln.strip()][-1:] or [""]
            detail = (
                last[0][:120]
                + (f"; left {left}" if left else "")
                + (f"; changed {changed}" if changed else "")
            )
            rows.append((f"{name} {sig.name}", kind, detail))
            shutil.rmtree(d, ignore_errors=True)
    return rows


def _writes(name: str, data: bytes) -> Callable[[Path], object]:
    """Return a setup writing ``data`` to ``name`` in the case folder."""
    return lambda d: (d / name).write_bytes(data)


def _mutates_map(rng: random.Random, inputs: Inputs) -> Callable[[Path], object]:
    """Return a setup writing a mutated map into the case folder."""
    return lambda d: mutate_map(rng, inputs, d)


def fuzz_cases(inputs: Inputs, n_log: int, n_mcap: int, n_map: int, seed: int) -> list[Case]:
    """Return the seeded mutation cases per reader."""
    rng = random.Random(seed)
    cases: list[Case] = []
    for k in range(n_log):
        data = mutate_log(rng, inputs.log_lines)
        gz = rng.random() < 0.1
        name = "case.log.gz" if gz else "case.log"
        payload = gzip.compress(data) if gz else data
        if gz and rng.random() < 0.3:
            payload = payload[: rng.randrange(len(payload))]
        r = rng.random()
        if r < 0.7:
            args = ["run", name, *FUZZ_ARGS, "--trajectory", "t.tum", "--summary-json", "s.json"]
        elif r < 0.85:
            args = ["convert", name, "-o", "out.mcap"]
        else:
            args = ["convert", name, "--skip-bad-lines", "-o", "out.mcap"]
        cases.append(Case(f"log-{k:04d}", "course log", args, _writes(name, payload)))
    for k in range(n_mcap):
        if rng.random() < 0.4:
            data = mutate_scan_fields(rng, inputs)
        else:
            data = mutate_bytes(rng, inputs.mcap_raw if rng.random() < 0.6 else inputs.mcap)
        args = ["run", "case.mcap", *FUZZ_ARGS, "--trajectory", "t.tum", "--mcap-out", "o.mcap"]
        cases.append(Case(f"mcap-{k:04d}", "MCAP", args, _writes("case.mcap", data)))
    for k in range(n_map):
        sub = random.Random(rng.random())
        args = ["run", str(inputs.log_path), "--map", "map.yaml", *FUZZ_ARGS]
        cases.append(Case(f"map-{k:04d}", "ROS map", args, _mutates_map(sub, inputs)))
    return cases
