#!/usr/bin/env python3
"""Load a bedload log's particle states into polars and compute the existence probability p(y).

    load_log.py LOG.mcap [--stage spt|mpt] [--skip SECONDS] [--csv OUT.csv]

A worked example of reading a log (LOG-FORMAT.md, format 1) from Python with
nothing but the `mcap`, `msgpack` and `polars` packages; the built-in analyser
(`bedload` itself) computes this and much more. Data channels are MessagePack
(`msgpack`, the default) or JSON (`json`, `log.encoding`), the same fields
either way; each message is decoded by its channel's `message_encoding`. It

1. reads `/STAGE/state` (default `/mpt/state`) into a DataFrame with one row
   per particle sample: columns t, step, id, x, xu, y, u, v (SI units: s, m,
   m/s). Step 0, the initial state, is not a sample and is skipped; so are
   samples with t < --skip;
2. reads the particle diameter d from the `bedload.run` metadata, whose
   `config` value is the run's resolved config as JSON: config["particle"]["diameter"];
3. bins the height y/d (the centre above the bed-sphere centres, in d; a grain
   resting on a crest is at 1.0) in bins of 0.25 d from 0 to 12 d and computes
   p = count in bin / all samples / bin width (in d), so that the sum of
   p * width plus the fraction outside the range is 1.

It prints d, the sample count, the fraction outside the range and the table
(bin_lo, bin_hi, count, p; heights in units of d), and with --csv writes the
table as CSV.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import msgpack
import polars as pl
from mcap.reader import make_reader

BIN_WIDTH, LO, HI = 0.25, 0.0, 12.0  # bins of height y/d, in d (MODEL.md section 11 defaults)
COLUMNS = {"t": pl.Float64, "step": pl.UInt64, "id": pl.UInt32, "x": pl.Float64, "xu": pl.Float64,
           "y": pl.Float64, "u": pl.Float64, "v": pl.Float64}


def read_diameter(path: Path) -> float:
    """d (m) from the `bedload.run` metadata record's `config` JSON."""
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "bedload.run":
                return float(json.loads(record.metadata["config"])["particle"]["diameter"])
    raise SystemExit(f"{path}: no bedload.run metadata record")


def decode(encoding: str, data: bytes) -> dict:
    """A data message as a dict, by its channel's encoding (`msgpack` or `json`)."""
    if encoding == "msgpack":
        return msgpack.unpackb(data, raw=False)
    if encoding == "json":
        return json.loads(data)
    raise SystemExit(f"unknown message encoding {encoding!r}")


def load_states(path: Path, stage: str = "mpt", skip: float = 0.0) -> pl.DataFrame:
    """One row per particle sample of `/STAGE/state`; step 0 and t < skip left out."""
    cols: dict[str, list] = {name: [] for name in COLUMNS}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=[f"/{stage}/state"]):
            s = decode(channel.message_encoding, message.data)
            if s["step"] == 0 or s["t"] < skip:
                continue
            n = len(s["id"])
            cols["t"].extend([s["t"]] * n)  # State is a struct of arrays: repeat t and step
            cols["step"].extend([s["step"]] * n)
            for name in ("id", "x", "xu", "y", "u", "v"):
                cols[name].extend(s[name])
    return pl.DataFrame(cols, schema=COLUMNS)


def existence_probability(samples: pl.DataFrame, d: float, width: float = BIN_WIDTH, lo: float = LO,
                          hi: float = HI) -> tuple[pl.DataFrame, float]:
    """p(y) in bins [bin_lo, bin_hi) of height y/d; returns the table and the fraction outside."""
    n_bins = round((hi - lo) / width)
    total = samples.height
    k = ((pl.col("y") / d - lo) / width).floor().cast(pl.Int64).alias("k")
    counts = (samples.select(k).filter((pl.col("k") >= 0) & (pl.col("k") < n_bins))
              .group_by("k").agg(pl.len().alias("count")))
    table = (
        pl.DataFrame({"k": list(range(n_bins))}, schema={"k": pl.Int64})
        .join(counts, on="k", how="left")
        .with_columns(pl.col("count").fill_null(0).cast(pl.Int64))
        .sort("k")
        .select(
            (lo + pl.col("k") * width).alias("bin_lo"),
            (lo + (pl.col("k") + 1) * width).alias("bin_hi"),
            "count",
            (pl.col("count") / max(total, 1) / width).alias("p"),
        )
    )
    inside = int(table["count"].sum())
    outside = (total - inside) / total if total else 0.0
    return table, outside


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Existence probability p(y) of a bedload log's particle samples.")
    ap.add_argument("log", type=Path, help="the .mcap log")
    ap.add_argument("--stage", choices=("spt", "mpt"), default="mpt", help="which stage's /STAGE/state (default mpt)")
    ap.add_argument("--skip", type=float, default=0.0, help="drop samples with t < SKIP seconds (default 0)")
    ap.add_argument("--csv", type=Path, help="also write the p(y) table as CSV to this file")
    args = ap.parse_args(argv)

    d = read_diameter(args.log)
    samples = load_states(args.log, args.stage, args.skip)
    if samples.height == 0:
        print(f"{args.log}: no samples on /{args.stage}/state (after step 0 and --skip {args.skip})", file=sys.stderr)
        return 1
    table, outside = existence_probability(samples, d)
    print(f"{args.log}: /{args.stage}/state, d = {d} m, {samples.height} samples "
          f"({samples['id'].n_unique()} particles, steps {samples['step'].min()}..{samples['step'].max()})")
    print(f"fraction outside {LO:g}..{HI:g} d: {outside:.6g}; "
          f"sum p*width + outside = {float((table['p'] * BIN_WIDTH).sum()) + outside:.6g}")
    with pl.Config(tbl_rows=-1, tbl_hide_dataframe_shape=True):
        print(table)
    if args.csv:
        table.write_csv(args.csv)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
