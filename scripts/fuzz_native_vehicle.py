"""Fuzz the FlexibleVehicle FMU through its native layer from the C host (issue 22's property).

Each trial is a random plan for native/fmi2_host.c: hostile values on random parameters and
inputs (NaN, +-inf, 1e308, negative, 2^31 - 1), wrong types and value references, strings of
random bytes, FMU states taken, set, freed, copied and sized in random order, steps at the right
and at wrong times. Every plan runs twice in a clean environment. The property: no hang (60 s),
no crash (exit by a signal), no fmi2Fatal, every status one of OK/Warning/Discard/Error, and the
two runs print the same lines (bit-exact reruns).

Usage: ``python scripts/fuzz_native_vehicle.py [TRIALS] [SEED]`` (after ``python build.py``);
prints one summary line, exit 1 if a trial broke the property.
"""

from __future__ import annotations

import random
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from native_support import clean_environment, compile_host, file_uri, library_of, load_lines  # noqa: E402

HOSTILE = ["nan", "inf", "-inf", "1e308", "-1e308", "-1", "0", "1e-300", "2147483647", "-2147483648", "5e-324"]


def plan_for(rng: random.Random, unzipped: Path, references: dict[str, tuple[int, str]]) -> list[str]:
    names = list(references)
    lines = load_lines(0, library_of(unzipped, "FlexibleVehicle"), file_uri(unzipped / "resources"), "fuzz")
    parameters = [n for n in names if references[n][1] == "parameter"]
    inputs = [n for n in names if references[n][1] == "input"]
    for name in rng.sample(parameters, k=rng.randint(0, 3)):
        vr, _ = references[name]
        command = rng.choice(["setr", "seti", "setb", "sets"])
        value = rng.choice(HOSTILE) if command != "sets" else bytes(rng.randrange(256) for _ in range(6)).hex()
        lines.append(f"{command} 0 {vr} {value}")
    lines += ["setup 0 0", "enter 0", "exit 0", "setr 0 %d 1.1" % references["air_density"][0],
              "setr 0 %d 336.4" % references["speed_of_sound"][0]]
    t = 0.0
    for _ in range(rng.randint(3, 12)):
        action = rng.random()
        if action < 0.45:
            h = rng.choice([1e-3, 1e-3, 5e-4, -1e-3, 0.0])
            at = t if rng.random() < 0.85 else rng.choice([t + 1.0, t - 1e-3, float("nan")])
            lines.append(f"step 0 {at!r} {h!r}")
            if at == t and h > 0:
                t += h      # the host does not know whether it was refused: the layer does
        elif action < 0.65:
            name = rng.choice(inputs)
            lines.append(f"setr 0 {references[name][0]} {rng.choice(HOSTILE + ['0.5', '100'])}")
        elif action < 0.9:
            command = rng.choice(["getstate", "getstate", "setstate", "freestate", "statesize"])
            if rng.random() < 0.2:
                lines.append(f"copystate 0 {rng.randrange(3)} {rng.randrange(3)}")
            lines.append(f"{command} 0 {rng.randrange(3)}")
        else:
            lines.append(f"{rng.choice(['getr', 'geti', 'getb'])} 0 {rng.choice([0, 5, 99999, 2**31])}")
    lines += ["terminate 0", "free 0"]
    return lines


def main(argv: list[str]) -> int:
    import xml.etree.ElementTree as ET

    trials = int(argv[1]) if len(argv) > 1 else 30
    seed = int(argv[2]) if len(argv) > 2 else 0
    work = Path(tempfile.mkdtemp(prefix="fuzz-native-"))
    host = compile_host(work / "fmi2_host")
    unzipped = work / "FlexibleVehicle"
    with zipfile.ZipFile(ROOT / "build" / "FlexibleVehicle.fmu") as archive:
        archive.extractall(unzipped)
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    references = {v.get("name"): (int(v.get("valueReference")), v.get("causality", "local"))
                  for v in root.find("ModelVariables")}
    rng = random.Random(seed)
    counts = {"survived": 0, "hangs": 0, "crashes": 0, "wrong statuses": 0, "reruns differ": 0}
    for trial in range(trials):
        plan = work / f"plan{trial}.txt"
        plan.write_text("\n".join(plan_for(rng, unzipped, references)) + "\n", encoding="utf-8")
        outputs = []
        for _ in range(2):
            try:
                done = subprocess.run([str(host), str(plan)], capture_output=True, text=True, timeout=60,
                                      env=clean_environment(), cwd=work)
            except subprocess.TimeoutExpired:
                counts["hangs"] += 1
                outputs = None
                break
            if done.returncode < 0 or done.returncode > 2:
                counts["crashes"] += 1
                print(f"trial {trial}: exit {done.returncode}, plan {plan}", file=sys.stderr)
                outputs = None
                break
            statuses = [int(line.split()[2]) for line in done.stdout.splitlines()
                        if len(line.split()) == 3 and line.split()[2].lstrip("-").isdigit()
                        and line.split()[1].isdigit()]
            if any(status not in (0, 1, 2, 3) for status in statuses):
                counts["wrong statuses"] += 1
                print(f"trial {trial}: a status outside OK..Error, plan {plan}", file=sys.stderr)
                outputs = None
                break
            outputs.append([line for line in done.stdout.splitlines() if not line.startswith("log fuzz|0|logAll|started")])
        if outputs is None:
            continue
        if outputs[0] != outputs[1]:
            counts["reruns differ"] += 1
            continue
        counts["survived"] += 1
    print(f"{trials} trials (seed {seed}): " + ", ".join(f"{value} {key}" for key, value in counts.items()))
    return 0 if counts["survived"] == trials else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
