"""Fuzzing the loaders (hypothesis): AIM files, catalog templates, measurement CSVs and URDFs, from
random bytes and from valid files corrupted (bytes, lines, numbers). Whatever comes in, the only
exception out is a ModcalError, and no input takes long (the deadline). Derandomized, so every
run tries the same examples; ``EXAMPLES`` counts them."""

from __future__ import annotations

import shutil
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modcal_pin.assembly.catalog import default_catalog_dir, load_catalog
from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.exceptions import ModcalError
from modcal_pin.measurements.measurement_files import CsvOptions, csv_text, read_csv
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.loading import example_robot_data_urdf, from_urdf_text, load_model

pytestmark = pytest.mark.slow  # property-based fuzzing of every loader

ROOT = Path(__file__).resolve().parent.parent
FOLDER = Path(tempfile.mkdtemp(prefix="modcal-fuzz-"))
CATALOG = FOLDER / "catalog"
shutil.copytree(default_catalog_dir(), CATALOG)
EXAMPLES: Counter = Counter()

AIMS = [
    (ROOT / "examples" / name).read_bytes()
    for name in ("paper_scara.yaml", "scara_keyed.yaml", "paper_figure5.yaml")
]
TEMPLATES = [
    (default_catalog_dir() / name).read_bytes() for name in ("Lr1.yaml", "Lp2.yaml", "Jr1.yaml")
]
URDFS = [example_robot_data_urdf("ur10")[0].read_bytes()]
_ur10 = load_model("ur10", ["tool0"])
_rng = np.random.default_rng(0)
CSVS = [
    csv_text(simulate_measurements(_ur10, random_configurations(_ur10, 4, _rng), _rng, m)).encode()
    for m in ("pose", "position")
]
JUNK = [
    b"",
    b"0",
    b"-1",
    b"nan",
    b"inf",
    b"1e309",
    b"abc",
    b"\xff\xfe",
    b",",
    b":",
    b"- ",
    b"{",
    b"[",
    b"<",
    b">",
    b'"',
    b"'",
    b"\n",
    b"&",
    b"*a",
    b"!!python/object:os.system",
    b"<robot/>",
    b"0 0 0",
    b"(z,z)",
    b"x,x",
]


@st.composite
def mutated(draw, originals):
    """A valid file corrupted one to three times: bytes cut, inserted or replaced, lines dropped,
    doubled or swapped, a number changed into another or into junk, or the file cut short."""
    data = bytearray(draw(st.sampled_from(originals)))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(["cut", "insert", "line", "double", "swap", "number", "truncate"])
        )
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        junk = draw(st.sampled_from(JUNK) | st.binary(max_size=8))
        if kind == "cut":
            del data[at : at + draw(st.integers(1, 40))]
        elif kind == "insert":
            data[at:at] = junk
        elif kind == "truncate":
            del data[at:]
        elif kind == "number":
            digits = [i for i, b in enumerate(data) if chr(b).isdigit()]
            if digits:
                i = draw(st.sampled_from(digits))
                data[i : i + 1] = draw(
                    st.sampled_from([b"-", b"9" * 30, b"nan", b".", b"e", b"x"]) | st.just(junk)
                )
        else:
            lines = bytes(data).split(b"\n")
            k = draw(st.integers(0, len(lines) - 1))
            if kind == "line":
                lines[k] = junk
            elif kind == "double":
                lines.insert(k, lines[k])
            else:
                j = draw(st.integers(0, len(lines) - 1))
                lines[k], lines[j] = lines[j], lines[k]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


def inputs(originals):
    """Random bytes, random text, or a corrupted valid file."""
    return st.one_of(
        st.binary(max_size=200), st.text(max_size=200).map(str.encode), mutated(originals)
    )


FUZZ = settings(
    max_examples=150,
    deadline=2000,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def only_modcal_errors(what: str, action) -> None:
    EXAMPLES[what] += 1
    try:
        action()
    except ModcalError:
        return
    EXAMPLES[f"{what} accepted"] += 1


@settings(FUZZ, max_examples=300)
@given(content=inputs(AIMS), suffix=st.sampled_from([".yaml", ".json"]))
def test_aim_files(content, suffix):
    path = FOLDER / f"robot{suffix}"
    path.write_bytes(content)

    def load():
        compiled = aim_to_urdf(path)  # load, check against the catalog, compile
        from_urdf_text(compiled.urdf, compiled.leaf_frames)

    only_modcal_errors("AIM", load)


@FUZZ
@given(content=inputs(TEMPLATES), name=st.sampled_from(["Lr1.yaml", "Lp2.yaml", "Jr1.yaml"]))
def test_catalog_templates(content, name):
    original = (default_catalog_dir() / name).read_bytes()
    (CATALOG / name).write_bytes(content)
    try:
        only_modcal_errors("catalog", lambda: load_catalog(CATALOG))
    finally:
        (CATALOG / name).write_bytes(original)


@settings(FUZZ, max_examples=400)
@given(content=inputs(CSVS), unit=st.sampled_from(["m", "mm"]))
def test_measurement_csvs(content, unit):
    path = FOLDER / "data.csv"
    path.write_bytes(content)
    only_modcal_errors("CSV", lambda: read_csv(path, CsvOptions(length_unit=unit)))


@settings(FUZZ, max_examples=200)
@given(content=inputs(URDFS))
def test_urdfs(content):
    text = content.decode("utf-8", "replace")
    only_modcal_errors("URDF", lambda: from_urdf_text(text, None, source="fuzz.urdf"))


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    shutil.rmtree(FOLDER, ignore_errors=True)
    print(f"\nfuzz examples run: {dict(EXAMPLES)}")
