"""The results table of a campaign, written as cases finish: Parquet or CSV by suffix.

CSV (.csv): rows are appended and flushed as they come; a row with a column the header
lacks rewrites the file with the wider header (atomically: a temporary file renamed).

Parquet (.parquet, .pq): a Parquet file's footer is written last, so an interrupted writer
leaves nothing readable. Finished rows therefore go, one small complete file per batch,
into RESULTS.parts/ (each written to a temporary name and renamed); closing the table (the
campaign's end, Ctrl-C, an error) merges RESULTS and its parts into one RESULTS file with
one schema and removes the parts. A campaign killed outright leaves its parts, and
--resume (or `read_rows`) takes them in.

Both end sorted by case_index, so that the same campaign gives the same table row for row
whatever the executor and the order cases finished in.
"""

import csv
import glob
import os
import shutil

PARQUET_SUFFIXES = (".parquet", ".pq")


def is_parquet(path: str) -> bool:
    return path.lower().endswith(PARQUET_SUFFIXES)


def open_table(path: str, resume: bool):
    table = ParquetTable(path) if is_parquet(path) else CsvTable(path)
    if resume:
        table.rows = table.read()
    elif table.exists():
        raise FileExistsError(path)
    else:
        table.start()
    return table


def read_rows(path: str) -> list[dict]:
    """Every row of RESULTS (and, for Parquet, of the parts an interrupted run left)."""
    if is_parquet(path):
        return ParquetTable(path).read()
    return CsvTable(path).read()


class CsvTable:
    def __init__(self, path: str):
        self.path = path
        self.rows: list[dict] = []
        self.columns: list[str] = []

    def exists(self) -> bool:
        return os.path.exists(self.path)

    def start(self) -> None:
        pass  # the file appears with the first row

    def read(self) -> list[dict]:
        if not os.path.exists(self.path):
            return []
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            rows = [{k: _from_text(v) for k, v in row.items()} for row in reader]
        self.columns = list(reader.fieldnames or [])
        return rows

    def append(self, rows: list[dict]) -> None:
        self.rows += rows
        new = [k for row in rows for k in row if k not in self.columns]
        if new or not os.path.exists(self.path):
            self._rewrite()
            return
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writerows(_texts(row) for row in rows)

    def close(self) -> None:
        if not self.rows and not os.path.exists(self.path):
            return  # nothing ran (an unreachable scheduler): leave no file to refuse later
        self.rows.sort(key=lambda r: r["case_index"])
        self._rewrite()

    def _rewrite(self) -> None:
        for row in self.rows:
            for k in row:
                if k not in self.columns:
                    self.columns.append(k)
        tmp = self.path + ".tmp"
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows(_texts(row) for row in self.rows)
        os.replace(tmp, self.path)


def _texts(row: dict) -> dict:
    return {k: "" if v is None else v for k, v in row.items()}


def _from_text(value: str):
    if value == "" or value is None:
        return None
    if value in ("True", "False"):
        return value == "True"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


class ParquetTable:
    def __init__(self, path: str):
        self.path = path
        self.parts = path + ".parts"
        self.rows: list[dict] = []
        self._n = 0

    def exists(self) -> bool:
        return os.path.exists(self.path) or os.path.isdir(self.parts)

    def start(self) -> None:
        import pyarrow  # noqa: F401 - fail before any case runs if it is missing

        os.makedirs(self.parts, exist_ok=True)

    def read(self) -> list[dict]:
        import pyarrow.parquet as pq

        rows = []
        if os.path.exists(self.path):
            rows += pq.read_table(self.path).to_pylist()
        for part in sorted(glob.glob(os.path.join(self.parts, "part-*.parquet"))):
            rows += pq.read_table(part).to_pylist()
        return _dedupe(rows)

    def append(self, rows: list[dict]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.rows += rows
        os.makedirs(self.parts, exist_ok=True)
        while True:
            name = os.path.join(self.parts, "part-%06d.parquet" % self._n)
            self._n += 1
            if not os.path.exists(name):
                break
        tmp = name + ".tmp"
        pq.write_table(pa.Table.from_pylist(rows), tmp)
        os.replace(tmp, name)

    def close(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = sorted(_dedupe(self.rows), key=lambda r: r["case_index"])
        self.rows = rows
        if rows:
            columns = list(dict.fromkeys(k for row in rows for k in row))
            table = pa.Table.from_pylist([{k: row.get(k) for k in columns} for row in rows])
            tmp = self.path + ".tmp"
            pq.write_table(table, tmp)
            os.replace(tmp, self.path)
        shutil.rmtree(self.parts, ignore_errors=True)


def _dedupe(rows: list[dict]) -> list[dict]:
    """One row per case id (the last), as a part merged twice would repeat it."""
    return list({row["case_id"]: row for row in rows}.values())
