"""References counted in a batch's compiled step: numba's ``NRT_incref`` and ``NRT_decref`` calls.

numba counts the references to every array its compiled code hands around (a view such as
``a[i]``, a tuple built of arrays, an array-valued name whose life ends inside a branch, the
arguments of a function compiled apart) with an atomic increment and decrement of the array's
counter. In a kernel's per-environment loop those pairs cost about as much as the arithmetic
they guard (``perf record`` of a large batch shows the two functions among its hottest). This
benchmark counts them: it runs a batch under the GNU debugger (``gdb``, which
must be installed), counts every call of the two functions during ``--steps`` steps after a
warm-up, attributes each call to the compiled function that made it, and prints the counts per
environment step. A count, not a time: it does not depend on the machine's load, so two trees
compare exactly.

Run: ``python benchmarks/refcounts.py [--envs 64] [--steps 4] [--task path_planning]
[--reference DIR]`` (``DIR``: another checkout of the package, counted in the same run, beside
this one).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

_COUNTER = r'''
import collections, json, gdb
counts = collections.Counter()

class _Count(gdb.Breakpoint):
    def stop(self):
        caller = gdb.newest_frame().older()
        counts[(self.location, (caller.name() if caller else None) or "?")] += 1
        return False

refops = [_Count("NRT_incref"), _Count("NRT_decref")]
for breakpoint in refops:
    breakpoint.enabled = False
marks = [0]

class _Mark(gdb.Breakpoint):
    def stop(self):
        marks[0] += 1
        for breakpoint in refops:
            breakpoint.enabled = marks[0] == 1
        return False

gdb.execute("set breakpoint pending on")
_Mark("getppid")
gdb.execute("run")
with open(OUT, "w") as file:
    json.dump([[op, name, n] for (op, name), n in counts.items()], file)
'''
"""What gdb runs: the two counters, off until the child's first mark, on until its second."""

_MANGLED = re.compile(r"_ZN(?:7cpython)?((?:\d+[A-Za-z_]\w*?)+)B\d")


def kernel_name(symbol: str) -> str:
    """A compiled function's Python name (``usv_mujoco.vessel.coupling.apply_forces``) from its
    symbol, mangled (``_ZN10usv_mujoco6vessel8coupling12apply_forcesB3v49...``) or demangled
    (``usv_mujoco::suite::core::_after_physics[abi:v73]...``); its entry from Python
    (``cpython::...``) counts with it."""
    if "::" in symbol:
        name = symbol.split("[", 1)[0].split("(", 1)[0].replace("::", ".")
        return name.removeprefix("cpython.")
    match = _MANGLED.match(symbol)
    if not match:
        return symbol
    parts, text = [], match.group(1)
    while text and text[0].isdigit():
        digits = re.match(r"\d+", text).group()
        size = int(digits)
        parts.append(text[len(digits):len(digits) + size])
        text = text[len(digits) + size:]
    return ".".join(parts)


def child(task: str, envs: int, steps: int) -> None:
    """The measured process: a warm batch, then ``steps`` steps between two marks."""
    from usv_mujoco import suite

    batch = suite.load_batch("usv", task, envs, seeds=0, threads=1)
    rng = np.random.default_rng(0)
    count = batch.action_spec().num_values
    batch.reset()
    for _ in range(60):  # compiled, the A* cache warm, episodes under way
        batch.step(rng.integers(count, size=envs))
    actions = rng.integers(count, size=(steps, envs))
    os.getppid()  # the marks gdb stops at
    for action in actions:
        batch.step(action)
    os.getppid()


def count(task: str, envs: int, steps: int, package: Path | None = None) -> dict[str, int]:
    """Reference-count calls (increments and decrements) by compiled function, during
    ``steps`` steps of ``envs`` environments of ``task``, of the package in the checkout
    ``package`` (None: the one this interpreter imports)."""
    env = dict(os.environ)
    if package is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(package), env.get("PYTHONPATH", "")])
    measured = [sys.executable, __file__, "--child", "--task", task, "--envs", str(envs)]
    with tempfile.TemporaryDirectory() as folder:
        out, script = Path(folder) / "counts.json", Path(folder) / "count.py"
        script.write_text(f"OUT = {str(out)!r}\n{_COUNTER}")
        subprocess.run([*measured, "--steps", "1"], check=True, capture_output=True,
                       env=env)  # compiled before it is counted
        subprocess.run(["gdb", "-batch", "-ex", "set pagination off", "-x", str(script),
                        "--args", *measured, "--steps", str(steps)], check=True,
                       capture_output=True, env=env)
        rows = json.loads(out.read_text())
    totals: dict[str, int] = {}
    for _, symbol, n in rows:
        name = kernel_name(symbol)
        totals[name] = totals.get(name, 0) + n
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="path_planning")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--reference", type=Path, default=None,
                        help="another checkout of the package, counted beside this one")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.task, args.envs, args.steps)
        return
    if shutil.which("gdb") is None:
        sys.exit("benchmarks/refcounts.py needs the GNU debugger: apt-get install gdb")
    this = count(args.task, args.envs, args.steps, Path(__file__).resolve().parents[1])
    old = None if args.reference is None else count(args.task, args.envs, args.steps,
                                                    args.reference)
    per_step = 1.0 / (args.envs * args.steps)
    print(f"{args.task}, N = {args.envs}, {args.steps} steps: reference-count calls "
          f"(NRT_incref + NRT_decref) per environment step, by the compiled function that "
          f"made them")
    print("| compiled function | this |" + (" reference | this / reference |" if old else ""))
    print("|---|---:|" + ("---:|---:|" if old else ""))
    names = sorted(set(this) | set(old or {}), key=lambda name: -this.get(name, 0))
    rows = [(f"`{name}`", this.get(name, 0), (old or {}).get(name, 0)) for name in names]
    for label, n, before in [*rows, ("all", sum(this.values()), sum((old or {}).values()))]:
        line = f"| {label} | {n * per_step:.1f} |"
        if old:
            line += f" {before * per_step:.1f} | {n / before:.2f} |" if before else " 0 | - |"
        print(line)

if __name__ == "__main__":
    main()
