"""The table of a sweep on disk: a dataset folder of part files, one per chunk of samples.

    from simulation import sweep_table
    table = sweep_table.read_table("results/sweep/runs", sweep_table.schema(study))   # every row
    for part in sweep_table.read_parts("results/sweep/runs", kinds, ["controller", "verdict"]): ...

DIR/runs/part-<start>-<stop>.<fmt> holds the rows of samples start..stop-1 (run-major, then the
sweep's controllers), written atomically by whoever ran the chunk (a Dask worker writes its own
part: nothing goes through the client). The zero-padded names sort in run order, so the folder is
a dataset as it is: pandas.read_parquet(DIR/runs), pyarrow.dataset.dataset(DIR/runs) and
dask.dataframe.read_parquet(DIR/runs) read it without a merge (with format "csv":
pyarrow.dataset.dataset(DIR/runs, format="csv") or dask.dataframe.read_csv("DIR/runs/*.csv")).
Parquet through pyarrow when it is installed, CSV otherwise (floats written with repr: exact
round trip); every part has the schema of schema(study).

The folder may be an fsspec URL instead of a path (file://, memory://, s3://... with the protocol's
package installed; fsspec itself comes with the `study` extra): whoever runs a chunk writes its part
there through fsspec (a temporary name, then a move; on an object store the put of the whole
object is what makes it appear), and listing and reading go through it too. A plain path never
imports fsspec.
"""
from __future__ import annotations

import csv
import importlib.util
import io
import os
import re
import uuid
from pathlib import Path

import numpy as np

from .sweep_spec import OUTCOMES, SweepError

FORMATS = ("parquet", "csv")
DATASET = "runs"  # the dataset folder in the output folder
_PART = re.compile(r"part-(\d{10})-(\d{10})\.(parquet|csv)$")
_NUMPY = {"int": np.int64, "float": np.float64, "bool": np.bool_, "str": object}


def schema(study):
    """(column, kind) of a row, kind in int, float, str, bool."""
    cols = [("run", "int"), ("controller", "str")]
    cols += [(item.column, "int" if item.integer else "float") for item, _ in study.inputs]
    cols += [(k, "int" if k == "faults" else "bool" if k == "finite" else "float") for k in OUTCOMES]
    return cols + [("verdict", "str")]


def default_format():
    """parquet when pyarrow is installed (the [parquet] extra), else csv."""
    return "parquet" if importlib.util.find_spec("pyarrow") is not None else "csv"


def part_name(start, stop, fmt):
    return f"part-{start:010d}-{stop:010d}.{fmt}"


def is_url(location):
    return "://" in str(location)


def _fs(location):
    """(fsspec filesystem, its path) of a URL."""
    try:
        import fsspec
    except ImportError:
        raise SweepError(f"{location}: a URL dataset needs fsspec: pip install 'iwp-codegen[study]'") from None
    try:
        return fsspec.core.url_to_fs(str(location))
    except (ImportError, ValueError) as error:
        raise SweepError(f"{location}: not a dataset location fsspec can open ({error})") from None


def location(folder):
    """A dataset folder as given: a URL string stays one, anything else is a Path."""
    return str(folder).rstrip("/") if is_url(folder) else Path(folder)


def join(folder, name):
    """The file `name` in the dataset folder (a path or a URL)."""
    return f"{str(folder).rstrip('/')}/{name}" if is_url(folder) else Path(folder) / name


def make_folder(folder):
    if is_url(folder):
        fs, path = _fs(folder)
        fs.makedirs(path, exist_ok=True)
    else:
        Path(folder).mkdir(parents=True, exist_ok=True)


def parts(folder, fmt=None):
    """[(start, stop, path)] of the finished parts in folder, in run order (temporary files of an
    unfinished write are not parts)."""
    if is_url(folder):
        fs, root = _fs(folder)
        names = [p.rstrip("/").rsplit("/", 1)[-1] for p in fs.ls(root, detail=False)] if fs.isdir(root) else []
        files = [(name, join(folder, name)) for name in names]
    else:
        folder = Path(folder)
        if not folder.is_dir():
            return []
        files = [(path.name, path) for path in folder.iterdir()]
    out = []
    for name, path in files:
        m = _PART.match(name)
        if m and (fmt is None or m.group(3) == fmt):
            out.append((int(m.group(1)), int(m.group(2)), path))
    return sorted(out)


def write_table(columns, path, fmt, kinds):
    """Write {column: values} atomically: a temporary file of its own (two attempts at the same
    chunk, e.g. a task re-run after its worker was lost, never write into one file), then a rename
    (a move through fsspec when path is a URL)."""
    if is_url(path):
        fs, target = _fs(path)
        folder, name = target.rsplit("/", 1)
        tmp = f"{folder}/.{name}.{uuid.uuid4().hex}.tmp"
        try:
            with fs.open(tmp, "wb") as f:
                _write(columns, f, fmt, kinds)
            fs.mv(tmp, target)
        finally:
            if fs.exists(tmp):
                fs.rm(tmp)
        return
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as f:
            _write(columns, f, fmt, kinds)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write(columns, f, fmt, kinds):
    """The table into the open binary file f."""
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
        table = pa.table({name: pa.array(np.asarray(columns[name]).tolist(), type=types[kind])
                          for name, kind in kinds})
        pq.write_table(table, f)
        return
    text = io.TextIOWrapper(f, newline="", encoding="utf-8")
    writer = csv.writer(text)
    writer.writerow([name for name, _ in kinds])
    for i in range(len(columns[kinds[0][0]])):
        writer.writerow([repr(float(columns[n][i])) if k == "float" else str(columns[n][i]) for n, k in kinds])
    text.flush()
    text.detach()


def _open(path):
    """A binary file of a path or a URL (fsspec)."""
    if is_url(path):
        fs, target = _fs(path)
        return fs.open(target, "rb")
    return open(path, "rb")


def _read_file(path, kinds, columns):
    suffix = str(path).rsplit(".", 1)[-1]
    with _open(path) as f:
        if suffix == "parquet":
            import pyarrow.parquet as pq
            data = pq.read_table(f, columns=None if columns is None else list(columns)).to_pydict()
            if columns is None and [name for name, _ in kinds] != list(data):
                raise SweepError(f"{path}: its columns {list(data)} are not this sweep's {[n for n, _ in kinds]}")
        else:
            reader = csv.reader(io.TextIOWrapper(f, newline="", encoding="utf-8"))
            header = next(reader)
            if [name for name, _ in kinds] != header:
                raise SweepError(f"{path}: its columns {header} are not this sweep's {[n for n, _ in kinds]}")
            wanted = [(i, name) for i, name in enumerate(header) if columns is None or name in columns]
            data = {name: [] for _, name in wanted}
            for line in reader:
                for i, name in wanted:
                    data[name].append(line[i])
            conv = {"int": int, "float": float, "bool": lambda t: t == "True", "str": str}
            data = {name: [conv[kind](v) for v in data[name]] for name, kind in kinds if name in data}
    kind_of = dict(kinds)
    names = [n for n, _ in kinds] if columns is None else list(columns)
    return {name: np.array(data[name], dtype=_NUMPY[kind_of[name]]) for name in names}


def read_parts(path, kinds, columns=None, stop_run=None):
    """The parts of a dataset folder (or one table file) one at a time: {column: numpy array} of
    `columns` (default all), in run order; stop_run: only the parts that start below it."""
    if is_url(path):
        fs, target = _fs(path)
        single = fs.isfile(target)
    else:
        path = Path(path)
        single = path.is_file()
    if single:
        yield _read_file(path, kinds, columns)
        return
    for start, _, part in parts(path):
        if stop_run is not None and start >= stop_run:
            return
        yield _read_file(part, kinds, columns)


def concat(tables, kinds, columns=None):
    names = [n for n, _ in kinds] if columns is None else list(columns)
    kind_of = dict(kinds)
    tables = list(tables)
    return {name: np.concatenate([t[name] for t in tables]) if tables else np.array([], dtype=_NUMPY[kind_of[name]])
            for name in names}


def read_table(path, kinds, columns=None, stop_run=None):
    """{column: numpy array} of every row of a dataset folder (or a table file), in run order;
    stop_run: only the rows of samples below it (whole parts: the caller cuts at a part's end)."""
    table = concat(read_parts(path, kinds, columns, stop_run), kinds, columns)
    if stop_run is not None and "run" in table:
        keep = table["run"] < stop_run
        table = {k: v[keep] for k, v in table.items()}
    return table
