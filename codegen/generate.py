"""`make generate`: validate the config, refuse unstable gains, write generated/.

The output folder is a pure function of derive/, codegen/ and the config: no timestamps, no
absolute paths, so regenerating gives byte-identical files (tests/test_golden.py).
"""
from pathlib import Path

from derive import config as config_module, report, stability


def outputs(config):
    """The (file name, text) pairs written to the output folder, in a fixed order."""
    return [
        ("derivation_report.md", report.render()),
        ("stability.md", stability.table_markdown(config)),
    ]


def generate(config_path, out_dir, *, allow_unstable=False):
    config = config_module.load_config(config_path)
    stability.require_stable(config, allow_unstable=allow_unstable)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in outputs(config):
        path = out_dir / name
        path.write_text(text)
        written.append(path)
    return written
