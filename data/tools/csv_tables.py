"""The CSV reading and writing the data tools share: rows as dicts, and a
table written with Unix line ends (so a regenerated file is byte-identical)."""
import csv


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write(path, header, data):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(data)
