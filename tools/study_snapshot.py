"""A scaled-down copy of every study, stored, and the bitwise comparison of two such copies.

    python tools/study_snapshot.py run OUT [STUDY ...]  # from a checkout's root: each study, small, into OUT/<study>/
    python tools/study_snapshot.py compare OUT_A OUT_B

A refactoring that moves code but no number is checked by running ``run`` on the commit before it and on
the commit after it, then ``compare``: every stored run (``*.npz`` of a store) is matched to its
counterpart by its label and its settings (the store key, which hashes the code, and the names of the
settings' types may differ), and each of its arrays must be equal bit for bit, its metadata equal but for
what records time and place; every JSON output (validations, analyses) must be equal but for its timings.
This is a developer tool: it imports nothing of the project, it runs the studies' command lines.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

STUDIES = {
    "instruction_time": ["--days", "30", "--warmup", "10,5", "--seeds", "1", "--settings", "itpi_0d,fixed_1.20"],
    "itpi_ablation": ["--days", "30", "--warmup", "10,5", "--seeds", "1", "--settings", "operator,itpi_0d",
                      "--cells", "blocks/consistent,daily/authors_fines_div10/tank5"],
    "controller_comparison": ["--scenarios", "dry", "--days", "0.5", "--no-sweep",
                              "--controllers", "fixed_2.0,operator,itpi,nmpc_perfect_ekf"],
    "controller_comparison.tariffs": ["--tariffs", "tou", "--scenarios", "dry", "--days", "0.5", "--no-sweep",
                                      "--controllers", "fixed_2.0,price_rule,nmpc_multi"],
    "bsm1_scoreboard": ["--rows", "open_loop,default,operator,abac_ff,default_3,abac_3", "--weathers", "dry",
                        "--days", "2"],
    "setpoint_sweep": ["--weathers", "dry"],
    "rl_training": ["--algo", "td3", "--seeds", "1", "--days", "2", "--validate-every", "1", "--validation-days",
                    "1", "--validation-seeds", "1", "--eval-days", "116", "--eval-seeds", "1", "--startup", "none",
                    "--sanity", "none", "--n-envs", "1"],
    "do_loop_analysis": [],
    "bsm2_validation": [],
}
"""Each study's scaled-down options (beside --store/--out, which ``run`` adds)."""
JSON_OUTPUTS = ("reports/data/bsm1_validation.json", "reports/data/abac_comparison.json")
"""Studies without a store option: run as they are, their JSON copied."""
IGNORED_META = {"key", "content_sha256", "elapsed_s", "wall_s", "cpu_s", "started", "finished", "host", "jit_used",
                "model_version", "code_version", "code_sha256", "source_sha256", "signature", "command", "where",
                "settings_key"}
"""Metadata fields that record time, place or the code's version, not a number of the run."""


def run(out: Path, only=()) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for study, opts in STUDIES.items():
        if only and study not in only:
            continue
        dest = out / study
        args = [sys.executable, "-m", f"experiments.{study}", *opts, "--out", str(dest / "out")]
        if study not in ("do_loop_analysis", "bsm2_validation"):
            args += ["--store", str(dest / "store"), "--no-progress", "--workers", "2"]
        elif study == "do_loop_analysis":
            args += ["--store", str(dest / "store")]
        else:
            args += ["--no-progress"]
        t0 = time.time()
        print(f"== {study}: {' '.join(args[2:])}", flush=True)
        done = subprocess.run(args, capture_output=True, text=True)
        (dest).mkdir(parents=True, exist_ok=True)
        (dest / "log.txt").write_text(done.stdout + done.stderr)
        print(f"   exit {done.returncode} in {time.time() - t0:.0f} s", flush=True)
    if only:
        return
    for cmd, path in ((["experiments.bsm1_validation"], JSON_OUTPUTS[0]),
                      (["experiments.abac_comparison", "--out", str(out / "abac_comparison.json")], None)):
        print(f"== {cmd[0]}", flush=True)
        done = subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True)
        print(f"   exit {done.returncode}", flush=True)
        if path is not None and Path(path).exists():
            (out / Path(path).name).write_bytes(Path(path).read_bytes())


def _strip(obj):
    """Settings or metadata without the fields ``IGNORED_META`` and the names of types."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in IGNORED_META and k != "__type__"}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _identity(path: Path) -> str:
    with np.load(path, allow_pickle=False) as z:
        if "meta" in z.files:
            meta = json.loads(str(z["meta"]))
            settings = meta.get("settings")
        else:
            settings = None
    if settings is None and path.name.endswith(".result.npz"):
        side = Path(str(path).replace(".result.npz", ".result.json"))
        settings = json.loads(side.read_text()).get("settings") if side.exists() else None
    label = path.name.rsplit("-", 1)[0]
    return label + "|" + json.dumps(_strip(settings), sort_keys=True)


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _equal_json(a, b, where: str, problems: list) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in IGNORED_META or k.endswith(("_s", "_ms")) or "time" in k or "wall" in k:
                continue
            if k not in a or k not in b:
                problems.append(f"{where}.{k}: only in {'A' if k in a else 'B'}")
                continue
            _equal_json(a[k], b[k], f"{where}.{k}", problems)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            problems.append(f"{where}: {len(a)} against {len(b)} items")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            _equal_json(x, y, f"{where}[{i}]", problems)
    elif isinstance(a, str) and isinstance(b, str) and ("of CPU" in a or "wall time" in a):
        return  # a text of timings
    elif a != b and not (a != a and b != b):  # NaN equals NaN here
        problems.append(f"{where}: {a!r} against {b!r}")


def compare(a: Path, b: Path) -> int:
    problems, n_runs, n_arrays = [], 0, 0
    files_b = {}
    for p in b.rglob("*.npz"):
        try:
            files_b.setdefault(_identity(p), []).append(p)
        except (zipfile.BadZipFile, ValueError, OSError) as exc:
            problems.append(f"{p}: unreadable ({exc})")
    for p in sorted(a.rglob("*.npz")):
        ident = _identity(p)
        match = files_b.get(ident)
        if not match:
            problems.append(f"{p.relative_to(a)}: no counterpart in {b}")
            continue
        q = match.pop(0)
        n_runs += 1
        xa, xb = _arrays(p), _arrays(q)
        for k in sorted(set(xa) | set(xb)):
            if k not in xa or k not in xb:
                problems.append(f"{p.relative_to(a)}: array {k} only in {'A' if k in xa else 'B'}")
            elif k in ("meta", "__key__"):
                if k == "meta":
                    _equal_json(json.loads(str(xa[k])), json.loads(str(xb[k])), f"{p.relative_to(a)}:meta", problems)
            elif "time_s" in k or "wall" in k:
                continue
            elif xa[k].dtype != xb[k].dtype or xa[k].shape != xb[k].shape or xa[k].tobytes() != xb[k].tobytes():
                problems.append(f"{p.relative_to(a)}: array {k} differs")
            else:
                n_arrays += 1
    left = [p for ps in files_b.values() for p in ps]
    problems += [f"{p.relative_to(b)}: no counterpart in {a}" for p in left]
    n_json = 0
    for p in sorted(a.rglob("*.json")):
        if ".result.json" in p.name or p.parent.name == "store" or "store" in p.parts:
            continue
        q = b / p.relative_to(a)
        if not q.exists():
            problems.append(f"{p.relative_to(a)}: no counterpart in {b}")
            continue
        n_json += 1
        _equal_json(json.loads(p.read_text()), json.loads(q.read_text()), str(p.relative_to(a)), problems)
    for line in problems:
        print(line)
    print(f"{n_runs} stored runs matched, {n_arrays} arrays bitwise equal, {n_json} JSON outputs compared; "
          f"{len(problems)} difference(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "run":
        run(Path(sys.argv[2]).resolve(), tuple(sys.argv[3:]))
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
    else:
        sys.exit(__doc__)
