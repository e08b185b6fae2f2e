"""Build the shipped glider corpus (``rlpomcp/assets/glider/corpus/``) and the trimmed reader fixtures.

Run by a developer, never at run or test time::

    python scripts/build_glider_assets.py SOURCE_DIR [--new-only]

where ``SOURCE_DIR`` holds the original files and their PROVENANCE, laid out as ``DEPLOYMENTS`` names them.

``--new-only`` rebuilds only the generation-2 deployments and the raw-format fixtures, leaving the first
13's parquet files (and so their hashes) as they are.

For each of the 21 deployments (the first 13, then the 8 of ``more2/`` in the raw formats gliders write,
generation 2) it runs the package's own reader on the original files and writes the
reader's table as ``<id>.parquet`` (zstd), its units / cleaning / attributes into ``index.json`` and the
source's PROVENANCE beside it. It also writes trimmed copies of one real file per format into
``tests/data/real/`` (the first rows of each file's sample dimension, every attribute kept) with the
PROVENANCE, for the reader tests.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import shutil
import sys
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlpomcp.data.readers import read_netcdf, read_trajectory  # noqa: E402

OUT = ROOT / "rlpomcp" / "assets" / "glider" / "corpus"
FIXTURES = ROOT / "tests" / "data" / "real"

#: dataset id -> (source paths relative to the glider folder, PROVENANCE path or None, format).
DEPLOYMENTS: dict[str, tuple[tuple[str, ...], str | None, str]] = {
    "whoi_406-20160902T1700": (("../erddap/whoi_406-20160902T1700.cassette.yaml",), None, "ERDDAP .csvp"),
    "Smilla77-20221208T1145": (("voto_nrt.nc",), None, "pyglider / VOTO timeseries netCDF4"),
    "SG542": (("sg542",), None, "Seaglider basestation dives (sg_data_point)"),
    "ooi_ga538_2016": (("more/ooi_ga538_2016/ga_538-20151124T1730-delayed.nc",),
                       "more/ooi_ga538_2016/PROVENANCE.txt", "ERDDAP .nc reply (flat row, QARTOD)"),
    "sg015_labsea_2004": (("more/sg015_labsea_2004/sg015_20040929T140907_delayed.nc",
                           "more/sg015_labsea_2004/sg015_20050213T230253_delayed.nc"),
                          "more/sg015_labsea_2004/PROVENANCE.txt", "OG1 netCDF4"),
    "sg033_puertorico_2010": (("more/sg033_puertorico_2010/sg033_20100903T182416_delayed.nc",),
                              "more/sg033_puertorico_2010/PROVENANCE.txt", "OG1 netCDF4"),
    "voto_sea067_m37_2022": (("more/voto_sea067_m37_2022/nrt_SEA067_M37.nc",),
                             "more/voto_sea067_m37_2022/PROVENANCE.txt", "pyglider timeseries netCDF4"),
    "sg005_isr_2008": (("more/sg005_isr_2008",), "more/sg005_isr_2008/PROVENANCE.txt",
                       "Seaglider basestation dives (older sg_data_point layout)"),
    "sg249_nanoos_2024": (("more/sg249_nanoos_2024/sg249_nanoos_apr2024_dives010-039_merged.csv.gz",),
                          "more/sg249_nanoos_2024/PROVENANCE.txt", "plain CSV (merged basestation dives)"),
    "sg561_lofoten_2016": (("more/sg561_lofoten_2016/sg561_dives2-9_merged.csv.gz",),
                           "more/sg561_lofoten_2016/PROVENANCE.txt", "plain CSV (merged basestation dives)"),
    "spray_sp028_cugn_2023": (("more/spray_sp028_cugn_2023/sp028_20230202T1637_R.nc",),
                              "more/spray_sp028_cugn_2023/PROVENANCE.txt", "OG1 netCDF4 (Spray)"),
    "sg637_oban_2018": (("more/sg637_oban_2018/637_timeseries.nc",), "more/sg637_oban_2018/PROVENANCE.txt",
                        "bare netCDF3 timeseries, MATLAB datenum"),
    "ru29_challenger_2017": (("more/ru29_challenger_2017",), "more/ru29_challenger_2017/PROVENANCE.txt",
                             "IOOS NGDAC v2 profile netCDF"),
}  # fmt: skip

#: The deployments shipped second (generation 2; their windows come after the first 13's in every pool):
#: dataset id -> (folder under more2/, files under it (glob), reader format, format description).
RAW_DEPLOYMENTS: dict[str, tuple[str, str, str, str]] = {
    "cproof_rosie713_20190620": ("cproof_rosie713_20190620", "realtime_raw/*.[st]bd", "slocum-binary",
                                 "Slocum realtime binaries .sbd/.tbd + cac/ (dbdreader)"),
    "rutgers_ru28_20170424": ("rutgers_ru28_20170424", "*_dbd.dat", "slocum-ascii",
                              "Slocum DBD_ASC ascii (dbd2asc), lat/lon DDMM.mmmm"),
    "osu684_20250208": ("osu684_20250208", "*.[de]cd", "slocum-binary",
                        "Slocum compressed binaries .dcd/.ecd + cache/ (dbdreader; defective files skipped)"),
    "usf_bass_20160909": ("usf_bass_20160909", "rt_binary/*.[st]bd", "slocum-binary",
                          "Slocum realtime binaries .sbd/.tbd + cac/ (dbdreader)"),
    "usf_sam_20190909": ("usf_sam_20190909", "rt_binary/*.[st]bd", "slocum-binary",
                         "Slocum realtime binaries .sbd/.tbd + cac/ (dbdreader)"),
    "skio_modena_20150624": ("skio_modena_20150624", "delayed_binary/*.[de]bd", "slocum-binary",
                             "Slocum delayed-mode binaries .dbd/.ebd + cac/ (dbdreader)"),
    "unc_ramses_20170905": ("unc_ramses_20170905", "profiles_nc/*.nc", "netcdf",
                            "434 IOOS NGDAC v3 profile netCDF files"),
    "sea019_20180726": ("sea019_20180726", "raw/*.gz", "seaexplorer",
                        "SeaExplorer raw navigation + payload logs (gzip, ';'-separated, DDMM.mmm)"),
}  # fmt: skip

#: Today's three deployments: their attribution (the shared README's table).
EARLIER_PROVENANCE = {
    "whoi_406-20160902T1700": "IOOS Glider DAC ERDDAP (https://gliders.ioos.us/erddap, tabledap .csvp) reply "
    "for Slocum glider deployment whoi_406-20160902T1700, New England shelf, 2016-09-02..20. Source: "
    "ioos/gliderpy @ c6a050b8 : tests/cassettes/test_fetchers/test_standardise_variables.yaml (the "
    "cassette's body). IOOS Glider DAC data are public.",
    "Smilla77-20221208T1145": "VOTO glider 'Smilla', Bornholm Basin (Baltic), Dec 2022, netCDF4. Source: "
    "GliderToolsCommunity/GliderTools @ 9e4c287b : tests/data/voto_nrt.nc.",
    "SG542": "Seaglider SG542 dive files (netCDF3), Southern Ocean near 43 S 8.5 E, Jan/Feb 2016. Source: "
    "GliderToolsCommunity/GliderTools @ 9e4c287b : tests/data/p5420304.nc ... p5420309.nc.",
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_source(glider: Path, rels: tuple[str, ...]):  # noqa: ANN201
    paths = [glider / r for r in rels]
    if paths[0].suffix == ".yaml":
        import yaml

        from rlpomcp.data.readers import read_erddap_csv

        body = yaml.safe_load(paths[0].read_text())["interactions"][0]["response"]["body"]["string"]
        return read_erddap_csv(body, dataset_id="whoi_406-20160902T1700")
    if len(paths) > 1:
        return read_netcdf(paths)
    return read_trajectory(paths[0])


def read_raw_deployment(glider: Path, ds: str):  # noqa: ANN201
    """One generation-2 deployment read by the package's own reader; prints each defective file."""
    from rlpomcp.data.readers import read_raw

    folder, pattern, fmt, _ = RAW_DEPLOYMENTS[ds]
    files = sorted((glider / "more2" / folder).glob(pattern))
    if fmt == "netcdf":
        traj = read_netcdf(files)
        return type(traj)(ds, traj.table, traj.units, f"more2/{folder}/{pattern}", traj.cleaning, traj.attrs)
    read = read_raw(fmt, files, dataset_id=ds)
    for p in read.problems:
        print(f"  {ds}: {'skipped' if p.skipped else 'partly read'} {Path(p.path).name}: {p.problem}")
    return read.trajectory


def build_corpus(glider: Path, *, new_only: bool = False) -> None:
    """Write the shipped corpus; ``new_only`` keeps the first 13's files and index entries untouched."""
    OUT.mkdir(parents=True, exist_ok=True)
    index = {}
    todo = [(ds, rels, prov, fmt, 1) for ds, (rels, prov, fmt) in DEPLOYMENTS.items()]
    if new_only:
        old = json.loads((OUT / "index.json").read_text(encoding="utf-8"))
        index = {ds: {**old[ds], "generation": 1} for ds in DEPLOYMENTS}
        todo = []
    todo += [(ds, (f"more2/{f}/{pat}",), f"more2/{f}/PROVENANCE.txt", desc, 2)
             for ds, (f, pat, _, desc) in RAW_DEPLOYMENTS.items()]  # fmt: skip
    for ds, rels, prov, fmt, generation in todo:
        traj = read_source(glider, rels) if generation == 1 else read_raw_deployment(glider, ds)
        out = OUT / f"{ds}.parquet"
        table = traj.table.copy()
        for c in ("depth", "temperature", "salinity", "conductivity", "chlorophyll"):
            if c in table:  # float32 keeps 7 significant digits, more than any glider sensor resolves
                table[c] = table[c].astype(np.float32)
        if generation == 1:
            table.to_parquet(out, index=False, compression="zstd", compression_level=19)
        else:  # positions as float32 (< 1 m), times to the ms, floats byte-stream-split: ~1/3 the size
            floats = [c for c in table.columns if c != "time"]
            for c in ("latitude", "longitude"):
                table[c] = table[c].astype(np.float32)
            table["time"] = table["time"].dt.round("ms")
            table.to_parquet(out, index=False, compression="zstd", compression_level=19,
                             use_dictionary=False, use_byte_stream_split=floats)  # fmt: skip
        prov_name = f"{ds}.PROVENANCE.txt"
        if prov is not None:
            shutil.copyfile(glider / prov, OUT / prov_name)
        else:
            (OUT / prov_name).write_text(f"name: {ds}\n{EARLIER_PROVENANCE[ds]}\n", encoding="utf-8")
        index[ds] = {
            "file": out.name, "sha256": sha256(out), "rows": len(traj.table), "units": traj.units,
            "cleaning": asdict(traj.cleaning), "attrs": traj.attrs, "format": fmt,
            "source": ", ".join(rels), "provenance": prov_name, "generation": generation,
        }  # fmt: skip
        print(f"{ds}: {len(traj.table)} rows, {out.stat().st_size} bytes, {traj.variables}")
    (OUT / "index.json").write_text(json.dumps(index, indent=1, default=str) + "\n", encoding="utf-8")


def trim_netcdf(src: Path, dst: Path, n: int) -> None:
    """Copy ``src`` keeping the first ``n`` samples of every variable on its sample dimension."""
    from rlpomcp.data.netcdf import _sample_dim, open_netcdf

    nc = open_netcdf(src)
    dim = _sample_dim(nc)
    with src.open("rb") as f:
        classic = f.read(3) == b"CDF"
    dst.parent.mkdir(parents=True, exist_ok=True)
    if classic:
        from scipy.io import netcdf_file

        out = netcdf_file(dst, "w")
        reserved = set(out.__dict__)  # scipy keeps its own state (mode, fp...) beside the attributes
        for k, v in nc.attrs.items():
            if k not in reserved:
                setattr(out, k, v)
        out.createDimension(dim, min(n, nc.dims[dim]))
        for name, var in nc.variables.items():
            if var.dims != (dim,):
                continue
            data = var.load()[:n]
            if data.dtype.kind == "S":
                continue
            v = out.createVariable(name, data.dtype.newbyteorder("="), (dim,))
            v[:] = data
            for k, a in var.attrs.items():
                setattr(v, k, a)
        out.close()
        return
    import h5netcdf

    with h5netcdf.File(dst, "w") as out:
        out.attrs.update({k: v for k, v in nc.attrs.items()})
        out.dimensions = {dim: min(n, nc.dims[dim])}
        for name, var in nc.variables.items():
            if var.dims != (dim,):
                continue
            data = var.load()[:n]
            fill = var.attrs.get("_FillValue")
            kw = {"fillvalue": fill} if fill is not None else {}
            v = out.create_variable(name, (dim,), data=data, **kw)
            for k, a in var.attrs.items():
                if k != "_FillValue" and not str(k).startswith("DIMENSION"):
                    v.attrs[k] = a


#: netCDF fixtures trimmed to their first rows: file under more/ -> rows kept.
NETCDF_TRIMS = {
    "ooi_ga538_2016/ga_538-20151124T1730-delayed.nc": 1500,
    "sg015_labsea_2004/sg015_20050213T230253_delayed.nc": 1200,
    "voto_sea067_m37_2022/nrt_SEA067_M37.nc": 1200,
    "spray_sp028_cugn_2023/sp028_20230202T1637_R.nc": 600,
    "sg637_oban_2018/637_timeseries.nc": 900,
}


def build_fixtures(glider: Path) -> None:
    FIXTURES.mkdir(parents=True, exist_ok=True)
    more = glider / "more"
    trims = NETCDF_TRIMS
    for rel, n in trims.items():
        trim_netcdf(more / rel, FIXTURES / rel, n)
    whole = ["sg005_isr_2008/p0050001_20080606.nc", "sg005_isr_2008/p0050002_20080606.nc",
             "ru29_challenger_2017/ru29_20170129T223716Z_delayed.nc",
             "sg561_lofoten_2016/sg561_dives2-9_merged.csv.gz"]  # fmt: skip
    for rel in whole:
        (FIXTURES / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(more / rel, FIXTURES / rel)
    src = more / "sg249_nanoos_2024/sg249_nanoos_apr2024_dives010-039_merged.csv.gz"
    lines = gzip.decompress(src.read_bytes()).decode().splitlines(keepends=True)[:1500]
    dst = FIXTURES / "sg249_nanoos_2024" / "sg249_first1499rows.csv"
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("".join(lines), encoding="utf-8")
    for folder in {Path(r).parts[0] for r in [*trims, *whole, "sg249_nanoos_2024/x"]}:
        shutil.copyfile(more / folder / "PROVENANCE.txt", FIXTURES / folder / "PROVENANCE.txt")


def fixtures_readme(trims: dict[str, int]) -> str:
    """The README of ``tests/data/real/``."""
    return (
        "# Real glider files, one per format, for the reader tests\n\n"
        "Each folder holds a file of `SOURCE_DIR/more/<folder>/` and its PROVENANCE.txt. Files "
        "over ~500 kB were trimmed by `scripts/build_glider_assets.py` to the first rows of their sample "
        "dimension (every global and variable attribute kept, variables off that dimension dropped): "
        + ", ".join(f"`{r}` ({n} rows)" for r, n in trims.items())
        + ". `sg249_first1499rows.csv` is the header and first 1,499 rows of the merged CSV. The others are "
        "copied unchanged.\n\n"
        "The first corpus's three originals are here too, unchanged (they were `rlpomcp/assets/glider/` "
        "before the shipped corpus became parquet; their attribution is in "
        "`rlpomcp/assets/glider/corpus/<id>.PROVENANCE.txt`): `whoi_406-20160902T1700.csvp.gz` (IOOS Glider "
        "DAC ERDDAP reply; ioos/gliderpy @ c6a050b8), `voto_nrt.nc` (VOTO Smilla; GliderTools @ 9e4c287b "
        ": tests/data/voto_nrt.nc), `sg542/p54203NN.nc` (Seaglider SG542; GliderTools @ 9e4c287b : "
        "tests/data/p5420304.nc ... p5420309.nc).\n\n"
        "Raw glider logs, from `SOURCE_DIR/more2/<folder>/` (each PROVENANCE.txt is the source's, "
        "followed by the sha256 of every original and what was kept): `cproof_rosie713_20190620/` (Slocum "
        "`.sbd/.tbd` segments 157-159 and their `cac/`, unchanged), `osu684_20250208/` (Slocum compressed "
        "`.dcd/.ecd`: segment 0 cut to its first LZ4 blocks, the empty `01330012.ecd`, the `cache/`), "
        "`rutgers_ru28_20170424/` (DBD_ASC: the header and first 300 rows of one segment), "
        "`sea019_20180726/` (SeaExplorer navigation + payload logs of yos 100-101, unchanged).\n"
    )


#: Raw-format reader fixtures: folder -> (files copied whole, {file: what trimming keeps}).
RAW_FIXTURES = {
    "cproof_rosie713_20190620": ([f"realtime_raw/rosie_713-2019-166-0-{n}.{x}" for n in (157, 158, 159)
                                  for x in ("sbd", "tbd")] + ["cac/426bd56d.cac", "cac/6b016a2e.cac"], {}),
    "osu684_20250208": (["01330012.ecd", "cache/91a09fa4.cac", "cache/e699db92.cac"],
                        {"01330000.dcd": 4, "01330000.ecd": 3}),
    "rutgers_ru28_20170424": ([], {"ru28_2017_113_3_0_dbd.dat": 300}),
    "sea019_20180726": (["raw/sea019.54.gli.sub.100.gz", "raw/sea019.54.pld1.raw.100.gz",
                         "raw/sea019.54.gli.sub.101.gz", "raw/sea019.54.pld1.raw.101.gz"], {}),
}  # fmt: skip


def _lz4_blocks(data: bytes) -> list[bytes]:
    """The blocks of a compressed Slocum file (2-byte big-endian size, then an LZ4 block)."""
    out, i = [], 0
    while i < len(data):
        n = int.from_bytes(data[i : i + 2], "big")
        out.append(data[i : i + 2 + n])
        i += 2 + n
    return out


def build_raw_fixtures(glider: Path) -> None:
    """Copy (or trim) one real deployment per raw format into ``tests/data/real/<folder>/`` with a
    PROVENANCE.txt: the source's own PROVENANCE followed by what was copied and trimmed, with the
    sha256 of each original."""
    for folder, (whole, trims) in RAW_FIXTURES.items():
        src, dst = glider / "more2" / folder, FIXTURES / folder
        shutil.rmtree(dst, ignore_errors=True)
        lines = [
            "",
            "# copied into tests/data/real/ by scripts/build_glider_assets.py",
            "sha256 of the original, what was kept:",
        ]
        for rel in whole:
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src / rel, dst / rel)
            lines.append(f"  {sha256(src / rel)}  {rel}: copied unchanged")
        for rel, keep in trims.items():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            data = (src / rel).read_bytes()
            if rel.endswith(".dat"):
                text = data.decode("ascii").splitlines(keepends=True)
                n_tags = int(next(ln.split(":")[1] for ln in text if ln.startswith("num_ascii_tags")))
                (dst / rel).write_text("".join(text[: n_tags + 3 + keep]), encoding="ascii")
                what = f"the header and the first {keep} data rows"
            else:
                (dst / rel).write_bytes(b"".join(_lz4_blocks(data)[:keep]))
                what = (f"the first {keep} LZ4 blocks (of {len(_lz4_blocks(data))}); the record cut by "
                        "the trim reads as garbage (one corrupt timestamp)")  # fmt: skip
            lines.append(f"  {sha256(src / rel)}  {rel}: {what}")
        text = (src / "PROVENANCE.txt").read_text(encoding="utf-8")
        (dst / "PROVENANCE.txt").write_text(
            text.rstrip("\n") + "\n" + "\n".join(lines) + "\n", encoding="utf-8"
        )
        print(f"fixture {folder}: {sum(p.stat().st_size for p in dst.rglob('*') if p.is_file())} bytes")


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 1:
        sys.exit("usage: python scripts/build_glider_assets.py SOURCE_DIR [--new-only]")
    source = Path(args[0]).resolve()
    build_corpus(source, new_only="--new-only" in sys.argv)
    if "--new-only" not in sys.argv:
        build_fixtures(source)
    build_raw_fixtures(source)
    (FIXTURES / "README.md").write_text(fixtures_readme(NETCDF_TRIMS), encoding="utf-8")
