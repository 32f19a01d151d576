"""Build, run and replay the fuzz targets: one per controller and precision of a generated kit.

    python c_runtime/fuzz/fuzz.py build                 # build/fuzz/<prefix>/fuzz
    python c_runtime/fuzz/fuzz.py run --seconds 600     # libFuzzer per target, one after another
    python c_runtime/fuzz/fuzz.py replay                # the regression corpus, every build
    python c_runtime/fuzz/fuzz.py run --generated build/generated-projection   # another kit

The kit is generated/ (configs/paper.toml, the projection off) unless --generated names another
(`make fuzz FUZZ_CONFIG=projection` generates configs/projection.toml into
build/generated-projection and fuzzes that); its targets are built in build/fuzz/<kit folder's
name>/<prefix>/ (generated/'s in build/fuzz/<prefix>/) unless --build says otherwise.

Each target is the harness fuzz_controller.c with the glue contract.py writes from the generated
header, compiled with clang -fsanitize=fuzzer,address,undefined (UBSan aborts; no recovery)
against the generated controller source. `run` seeds each target's corpus (build/fuzz/<prefix>/
corpus) with the regression inputs and the raw reproducers of corpus/<prefix>/; libFuzzer saves
what it finds in build/fuzz/<prefix>/artifacts/. The classes in known_open.txt are tolerated by
`run` (they stop the input instead of aborting): they are open issues the regression corpus
already holds as strict xfails.
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import contract as contract_module  # noqa: E402  (it puts the checkout on sys.path)
from codegen import spec_schema  # noqa: E402
import regression  # noqa: E402

REPO = HERE.parents[1]
GENERATED = REPO / "generated"
BUILD = REPO / "build" / "fuzz"
CLANG = os.environ.get("IWP_FUZZ_CC", "clang")
CFLAGS = ("-g", "-O1", "-std=c11", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all",
          "-Wall", "-Wextra", "-Werror")


class FuzzError(RuntimeError):
    """A target cannot be built (no clang, no libFuzzer runtime) or the run went wrong."""


def targets(generated=GENERATED):
    """(controller, precision) of every controller build the kit's manifest.json lists (a subset
    after make generate CONTROLLERS=...), in its order: the list is the kit's, never typed here."""
    manifest = Path(generated) / "manifest.json"
    return [(c, p) for c, builds in json.loads(manifest.read_text())["controllers"].items() for p in builds]


def known_open():
    """{class: reason} from known_open.txt: violation classes with an open fix elsewhere."""
    classes = {}
    for line in (HERE / "known_open.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, reason = line.partition(" ")
            classes[name] = reason.strip()
    return classes


def default_build(generated):
    """Where the targets of a kit are built: build/fuzz for generated/, else a folder of its own."""
    generated = Path(generated).resolve()
    return BUILD if generated == GENERATED.resolve() else BUILD / generated.name


def target_dir(contract, build=BUILD):
    return Path(build) / contract.prefix


def build_target(controller, precision, *, generated=GENERATED, build=BUILD, source=None):
    """Compile one fuzz target; its executable path. source: another controller .c (tests)."""
    contract = contract_module.load(generated, controller, precision)
    folder = target_dir(contract, build)
    contract_module.write_target_header(contract, folder / "fuzz_target.h")
    exe = folder / "fuzz"
    source = Path(source) if source else contract.header.with_suffix(".c")
    inputs = [HERE / "fuzz_controller.c", source, folder / "fuzz_target.h", contract.header]
    if exe.exists() and all(exe.stat().st_mtime >= p.stat().st_mtime for p in inputs):
        return exe
    command = [CLANG, *CFLAGS, f"-I{folder}", f"-I{contract.header.parent}", str(HERE / "fuzz_controller.c"),
               str(source), "-lm", "-o", str(exe)]
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except FileNotFoundError:
        raise FuzzError(f"{CLANG} not found: run make setup (it installs clang and libclang-rt-14-dev)") from None
    if result.returncode != 0:
        raise FuzzError(f"building {exe} failed:\n{' '.join(command)}\n{result.stderr}")
    return exe


def regression_inputs(contract, build=BUILD):
    """(case or None, path) of every regression input of one build: the encoded cases, then the raw
    reproducers of corpus/<prefix>/."""
    folder = target_dir(contract, build) / "regression"
    folder.mkdir(parents=True, exist_ok=True)
    inputs = []
    for case in regression.CASES:
        if case.applies(contract):
            path = folder / case.name
            data = regression.encode(case, contract)
            if not path.exists() or path.read_bytes() != data:
                path.write_bytes(data)
            inputs.append((case, path))
    raw = HERE / "corpus" / contract.prefix
    if raw.is_dir():
        inputs += [(None, p) for p in sorted(raw.iterdir()) if p.is_file()]
    return inputs


def replay(exe, path, *, tolerate=()):
    """Run one input; (return code, stderr)."""
    env = dict(os.environ, IWP_FUZZ_TOLERATE=",".join(tolerate))
    result = subprocess.run([str(exe), str(path)], capture_output=True, text=True, env=env)
    return result.returncode, result.stderr


def fuzz(exe, contract, seconds, *, build=BUILD, tolerate=(), extra=(), corpus=None):
    """One libFuzzer campaign of `seconds`; (return code, stderr). corpus: the folder new inputs
    go to (default build/fuzz/<prefix>/corpus, kept from one campaign to the next)."""
    folder = target_dir(contract, build)
    corpus = Path(corpus) if corpus else folder / "corpus"
    artifacts = folder / "artifacts"
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts.mkdir(exist_ok=True)
    seeds = [p for _, p in regression_inputs(contract, build)]
    env = dict(os.environ, IWP_FUZZ_TOLERATE=",".join(tolerate))
    command = [str(exe), f"-max_total_time={seconds}", "-max_len=16384", "-timeout=10", "-rss_limit_mb=1024",
               f"-artifact_prefix={artifacts}/", "-print_final_stats=1", *extra, str(corpus),
               *sorted({str(p.parent) for p in seeds})]
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    return result.returncode, result.stderr


def _prefix(generated, controller, precision):
    """A build's C prefix as the kit names it (its plant's: iwp_ for generated/)."""
    return contract_module.header_path(generated, controller, precision).stem


def _select(names, generated=GENERATED):
    if not (Path(generated) / "manifest.json").is_file():
        raise FuzzError(f"{generated}: not a generated kit (no manifest.json): run iwp generate --out {generated}")
    chosen = targets(generated)
    if not chosen:
        raise FuzzError(f"{generated}: the kit has no controller header <controller>/<prefix><controller>_<f32|f64>.h")
    if names:
        wanted = set(names)
        chosen = [(c, p) for c, p in chosen if _prefix(generated, c, p) in wanted or c in wanted]
        if not chosen:
            raise FuzzError(f"no target named {', '.join(names)}; targets: "
                            + ", ".join(_prefix(generated, c, p) for c, p in targets(generated)))
    return chosen


def main(argv=None):
    parser = argparse.ArgumentParser(prog="fuzz.py", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("build", "run", "replay"):
        cmd = sub.add_parser(name)
        cmd.add_argument("targets", nargs="*", help="iwp_<controller>_<precision> or a controller (default: all)")
        cmd.add_argument("--generated", type=Path, default=GENERATED, metavar="DIR",
                         help="the generated kit to fuzz (default: generated/)")
        cmd.add_argument("--build", type=Path, metavar="DIR",
                         help="where its targets are built (default: build/fuzz, or build/fuzz/<kit folder name> "
                              "for another kit)")
        if name == "run":
            cmd.add_argument("--seconds", type=int, default=600, help="per target (default 600)")
    args = parser.parse_args(argv)
    generated = args.generated
    build = args.build or default_build(generated)
    try:
        chosen = _select(args.targets, generated)
        failed = []
        tolerate = tuple(known_open())
        for controller, precision in chosen:
            exe = build_target(controller, precision, generated=generated, build=build)
            contract = contract_module.load(generated, controller, precision)
            if args.command == "build":
                print(f"built {exe}")
            elif args.command == "run":
                print(f"fuzzing {contract.prefix} for {args.seconds} s (tolerated: {', '.join(tolerate) or 'none'})",
                      flush=True)
                code, err = fuzz(exe, contract, args.seconds, build=build, tolerate=tolerate)
                stats = [line for line in err.splitlines() if line.startswith(("stat::", "iwp-fuzz", "Done"))]
                print("\n".join(stats))
                if code != 0:
                    failed.append(contract.prefix)
                    print(err[-4000:])
            else:
                for case, path in regression_inputs(contract, build):
                    code, err = replay(exe, path)
                    verdict = "ok" if code == 0 else "VIOLATION"
                    reason = case.expected_failure(contract.prefix) if case else ""
                    expected = f" (expected: {reason})" if reason else ""
                    print(f"{contract.prefix} {path.name}: {verdict}{expected}")
                    if code != 0:
                        print("  " + next((line for line in err.splitlines() if "iwp-fuzz" in line or "ERROR" in line),
                                          err[-500:]))
                        if not reason:
                            failed.append(f"{contract.prefix}/{path.name}")
        if failed:
            print(f"fuzz.py: failures in {', '.join(failed)}", file=sys.stderr)
            return 1
        return 0
    except (FuzzError, contract_module.ContractError) as error:
        print(f"fuzz.py: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
