"""Shipping more deployments moves no deployment across the split and renumbers no existing window."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from rlpomcp.data.corpus import corpus_entries, embedded_index
from rlpomcp.scenarios.lake import describe_lake_split, list_lake_windows
from rlpomcp.scenarios.ocean import list_ocean_windows

#: Window ids of every pool in seed order, as the first shipped corpus (13 deployments) gave them.
GOLDEN = Path(__file__).resolve().parent / "golden" / "windows_first_corpus.json.gz"
#: Each shipped deployment's side (True: held out), as it was decided when it first landed.
SIDES = {
    "SG542": True, "sg005_isr_2008": True, "Smilla77-20221208T1145": False, "ooi_ga538_2016": False,
    "ru29_challenger_2017": False, "sg015_labsea_2004": False, "sg033_puertorico_2010": False,
    "sg249_nanoos_2024": False, "sg561_lofoten_2016": False, "sg637_oban_2018": False,
    "spray_sp028_cugn_2023": False, "voto_sea067_m37_2022": False, "whoi_406-20160902T1700": False,
    "osu684_20250208": True, "skio_modena_20150624": True, "cproof_rosie713_20190620": False,
    "rutgers_ru28_20170424": False, "usf_bass_20160909": False, "usf_sam_20190909": False,
    "unc_ramses_20170905": False, "sea019_20180726": False,
}  # fmt: skip
#: Ocean region of each held-out deployment (its PROVENANCE).
REGIONS = {"SG542": "Southern Ocean", "sg005_isr_2008": "Iceland-Scotland Ridge",
           "osu684_20250208": "Philippine Sea", "skio_modena_20150624": "Gulf of Mexico"}  # fmt: skip


def _pools() -> dict[str, list[str]]:
    out = {}
    for name, f, variants in (
        ("ocean-ctd", list_ocean_windows, (None, "temperature", "salinity", "conductivity")),
        ("lake-chlorophyll", list_lake_windows, (None, "chlorophyll")),
    ):
        for v in variants:
            for split in ("train", "test"):
                out[f"{name}:{v}:{split}"] = [r.window_id for r in f(v, split)]
    return out


def test_every_shipped_deployment_keeps_the_side_it_was_given():
    sides = {e.dataset_id: bool(e.held_out) for e in corpus_entries()}
    assert sides == SIDES and len(embedded_index()) == 21


def test_the_held_out_ocean_side_has_four_deployments_from_at_least_three_regions():
    held = {e.dataset_id for e in corpus_entries() if e.held_out and "temperature" in e.variables}
    assert len(held) >= 4 and len({REGIONS[ds] for ds in held}) >= 3
    test_sources = {w.split("/")[0] for w in _pools()["ocean-ctd:None:test"]}
    assert test_sources == held


def test_the_first_corpus_windows_keep_their_indices_and_new_ones_come_after():
    before = json.loads(gzip.decompress(GOLDEN.read_bytes()))
    now = _pools()
    first = {ds for ds, meta in embedded_index().items() if meta.get("generation", 1) == 1}
    for key, old in before.items():
        assert now[key][: len(old)] == old, f"{key}: a window of the first corpus moved"
        assert all(w.split("/")[0] not in first for w in now[key][len(old) :]), key
    assert len(now["ocean-ctd:None:test"]) > len(before["ocean-ctd:None:test"])


def test_the_lake_listing_says_why_a_deployment_gives_no_window_and_which_units_were_rescaled():
    text = describe_lake_split()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("spray_sp028_cugn_2023:"))
    assert "0 windows: all 19 blocks of up to 120 m rejected: 19 with a long side under 30 m" in line
    assert "distinct positions a median" in line and "one vertical profile" in line
    assert (
        "counts (raw fluorometer counts, no calibration applied): 16 windows of SG542, sg005_isr_2008" in text
    )
    assert "mg m-3 (calibrated chlorophyll-a): 150 windows of skio_modena_20150624" in text
