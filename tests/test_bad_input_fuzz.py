"""Property-based sweep (Hypothesis) over malformed and extreme case files and bb fit CSVs.

Whatever the input, ``pastex advise``, ``pastex run`` and ``pastex bb fit`` end in exit 0
or exit 2, never a traceback; an exit 2 names the key, column or line at fault and leaves
nothing behind; ``run`` goes on to the scene exactly when ``advise`` accepts the case; the
input classes of issue 13 (non-UTF-8 bytes, huge integers, deep nesting, values near the
float limits, sizes beyond the limits, h_max = 1; 1e308 cells, equal pressures, scaled
pressures, ``1_000`` and full-width digits, an extra cell, a second size or barrel column,
a NUL byte, a second barrel) are generated, and each is an explicit ``@example`` too.

CI runs a derandomized sweep sized to finish in well under a minute; ``-m validation`` runs
the same properties over many more (random) examples. No simulation starts: every scene's
``run`` is replaced by one that raises ``WouldRun`` (tests/scene_stubs.py). The hand-written
cases of the same classes are ``tests/test_bad_case_input.py`` and ``tests/test_bad_bb_csv.py``.
"""

import dataclasses
import importlib
import json
import math
import re
import sys
import tempfile
import typing
from decimal import Decimal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from pastex.case import INT_RANGE, NUMBER_RANGE
from pastex.cli import main
from pastex.scenes import SCENES
from tests.scene_stubs import WouldRun

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bb_cli import HEADER, good_rows  # noqa: E402

#: the CI profile: reproducible (derandomized), no example database, under a minute in all
CI = settings(max_examples=400, derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
#: the validation profile: the same properties over many more, random examples
LONG = settings(max_examples=3000, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# == case files ==============================================================================

def _schema(scene: str) -> dict:
    """Dotted key -> (type, param metadata) of every key of a scene's case schema."""
    modname, clsname = SCENES[scene]
    cls = getattr(importlib.import_module(modname), clsname)
    keys = {}
    for f in dataclasses.fields(cls):
        tp = typing.get_type_hints(cls)[f.name]
        if dataclasses.is_dataclass(tp):
            hints = typing.get_type_hints(tp)
            keys.update({f"{f.name}.{g.name}": (hints[g.name], g.metadata)
                         for g in dataclasses.fields(tp)})
        else:
            keys[f.name] = (tp, f.metadata)
    return keys


SCHEMAS = {scene: _schema(scene) for scene in SCENES}
BASES = {
    "rheometer": {"scene": "rheometer", "particles": {"count": 60}},
    "extrusion": {"scene": "extrusion"},
    "coupled die": {"scene": "extrusion", "coupling": {"enabled": True}},
    "column": {"scene": "column"},
    "channel": {"scene": "channel"},
}


@dataclasses.dataclass(frozen=True)
class Deep:
    """An array nested ``depth`` levels deep (rendered without recursion)."""

    depth: int


EXTREME_FLOATS = [0.0, -0.0, 5e-324, 1e-308, 2.2250738585072014e-308, 1e-101, 1e-100, 1e-30,
                  1e-12, 1e-3, 0.5, 1.0, 0.99, 1.01, 1e3, 1e12, 1e30, 1e100, 1e101, 1e300,
                  1.7976931348623157e308, -1.0, -1e308, math.inf, -math.inf, math.nan]
EXTREME_INTS = [0, -1, 1, 3, 100, 2**31 - 1, 2**31, 2_000_000_000, 3_000_000_000, 2**53 + 1,
                2**63 - 1, 2**63, -2**63 - 1, 10**30, 10**400, -10**400]

scalars = st.one_of(
    st.sampled_from(EXTREME_FLOATS), st.floats(),
    st.sampled_from(EXTREME_INTS), st.integers(),
    st.booleans(), st.text(max_size=12),
)
values = st.one_of(
    scalars, scalars, scalars,
    st.lists(scalars, max_size=4),
    st.builds(Deep, st.integers(2, 3000)),
    st.dictionaries(st.text(max_size=6), scalars, max_size=2),
)


def in_range(tp, meta):
    """Values a key's documented range accepts, pushed to its ends and to the float limits."""
    lo = meta.get("lo")
    hi = meta.get("hi")
    if meta.get("choices"):
        return st.sampled_from(meta["choices"])
    if typing.get_origin(tp) is tuple:      # the diameters: two of them, small first
        n = len(typing.get_args(tp))
        return st.lists(in_range(typing.get_args(tp)[0], meta), min_size=n,
                        max_size=n).map(sorted)
    if bool in _types(tp):
        return st.booleans()
    if int in _types(tp) and float not in _types(tp):
        low = int(lo) if lo is not None else INT_RANGE[0]
        high = int(hi) if hi is not None else INT_RANGE[1]
        ends = [v for v in (low, low + 1, high - 1, high, 2**31 - 1, 2**31, 10**9, 10**12)
                if low <= v <= high]
        return st.one_of(st.sampled_from(ends), st.integers(low, min(high, 10**7)))
    if float not in _types(tp):
        return st.text(max_size=8)
    if hi is not None and hi <= 0:
        # a range bounded above by zero or less (a suction): its values are negative
        top = float(hi)
        ends = [v for v in (top, math.nextafter(top, -math.inf), -1e-100, -1e-6, -1.0, -1e6,
                            -1e100, -NUMBER_RANGE[1]) if v <= top]
        below = st.floats(-100.0, math.log10(NUMBER_RANGE[1]), allow_nan=False,
                          allow_infinity=False).map(lambda e: -(10.0**e))
        return st.one_of(st.sampled_from(ends), below.filter(lambda v: v <= top))
    low = NUMBER_RANGE[0] if lo is None or lo <= 0 else float(lo)
    high = NUMBER_RANGE[1] if hi is None else float(hi)
    if lo is not None and lo < 0:
        low = -high
    ends = [v for v in (low, math.nextafter(low, math.inf), high, math.nextafter(high, -math.inf),
                        1e-100, 1e-30, 1e-6, 1e6, 1e30, 1e100) if low <= v <= high]
    positive = low > 0
    decades = st.floats(math.log10(low) if positive else -100.0, math.log10(high),
                        allow_nan=False, allow_infinity=False).map(lambda e: 10.0**e)
    inside = decades.filter(lambda v: low <= v <= high)
    return st.one_of(st.sampled_from(ends), inside)


@st.composite
def case_inputs(draw):
    """(file bytes, mutations, --out kind): a scene's base case with one to three keys changed."""
    base_name = draw(st.sampled_from(sorted(BASES)))
    data = json.loads(json.dumps(BASES[base_name]))
    scene = data["scene"]
    mutations = []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 2, 3]))):
        kind = draw(st.sampled_from(["set"] * 8 + ["unknown", "table"]))
        if kind == "set":
            key = draw(st.sampled_from(sorted(k for k in SCHEMAS[scene] if k != "scene")))
            tp, meta = SCHEMAS[scene][key]
            typed = (st.sampled_from(EXTREME_FLOATS) if float in _types(tp)
                     else st.sampled_from(EXTREME_INTS) if int in _types(tp) else values)
            # mostly values the key's own range accepts: what is left to refuse is the
            # combination, the float limits and the size limits
            value = draw(st.one_of(in_range(tp, meta), in_range(tp, meta), in_range(tp, meta),
                                   typed, values))
            _put(data, key, value)
        elif kind == "unknown":
            key = draw(st.sampled_from(["bogus", "particles.colour", "die.radius", "run.steps"]))
            value = draw(values)
            _put(data, key, value)
        else:   # a table where a value belongs, or a value where a table belongs
            key = draw(st.sampled_from(sorted({k.split(".")[0] for k in SCHEMAS[scene]})))
            value = draw(st.one_of(scalars, st.dictionaries(st.text(max_size=5), scalars,
                                                            max_size=2)))
            data[key] = value
        mutations.append((kind, key))
    # an unknown key a later change replaced is no longer there to refuse
    mutations = [(kind, key) for kind, key in mutations
                 if kind != "unknown" or _present(data, key)]
    if _refused_by_value(data, scene):
        mutations.append(("refuse", None))
    text = render(data).encode()
    if draw(st.integers(0, 9)) == 0:     # bytes that are not UTF-8, somewhere
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.sampled_from([b"\xff", b"\xe9", b"\xc3", b"\x80\x80"])) \
            + text[at:]
        mutations.append(("bytes", None))
    return text, tuple(mutations), draw(st.sampled_from(OUT_KINDS))


def _types(tp):
    return typing.get_args(tp) or (tp,)


def _present(data, key):
    section, _, name = key.rpartition(".")
    table = data.get(section) if section else data
    return isinstance(table, dict) and name in table


def _put(data, key, value):
    if "." in key:
        section, name = key.split(".", 1)
        if not isinstance(data.get(section), dict):
            data[section] = {}
        data[section][name] = value
    else:
        data[key] = value


def render(data: dict) -> str:
    """TOML text of a case dict (any values: the point is to write what TOML can hold)."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for name, table in data.items():
        if isinstance(table, dict):
            lines += ["", f"[{_key(name)}]"]
            lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v)
                else repr(v))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, Deep):
        return "[" * v.depth + "]" * v.depth
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"


def _refused_by_value(data: dict, scene: str) -> bool:
    """A value no key accepts: beyond the float range or 64 bits, or nested."""
    for key, (tp, _) in SCHEMAS[scene].items():
        if not _present(data, key):
            continue
        section, _, name = key.rpartition(".")
        value = (data[section] if section else data)[name]
        if isinstance(value, (Deep, list)) and typing.get_origin(tp) is not tuple:
            return True
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if float in _types(tp):
            if isinstance(value, int) and abs(value) > 1.7976931348623157e308:
                return True
            if not math.isfinite(value) or (value != 0 and not NUMBER_RANGE[0] <= abs(value)
                                            <= NUMBER_RANGE[1]):
                return True
        elif int in _types(tp) and isinstance(value, int):
            if not INT_RANGE[0] <= value <= INT_RANGE[1]:
                return True
    return False


def _must_refuse(text: bytes, mutations) -> bool:
    """Whether the input belongs to a class that must be exit 2 whatever else it holds."""
    try:
        text.decode("utf-8")
    except UnicodeDecodeError:
        return True
    return any(kind in ("unknown", "refuse") for kind, _ in mutations)


KNOWN_KEYS = sorted({k for schema in SCHEMAS.values() for k in schema}, key=len, reverse=True)


def _names_something(err: str, mutations) -> bool:
    """The message names a changed key or its table, the file, or a key of the schema."""
    for kind, key in mutations:
        if key is not None and (key in err or f"[{key.split('.')[0]}]" in err):
            return True
    return ("case file" in err or "unknown key" in err
            or any(re.search(rf"\b{re.escape(k)}\b", err) for k in KNOWN_KEYS if "." in k))


#: where ``pastex run --out`` points: fine, or each way an output directory can be wrong
OUT_KINDS = ("fresh", "fresh", "fresh", "fresh", "under a file", "a file", "not empty",
             "not empty, --overwrite", "unwritable")


def _tree(root: Path) -> list:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def check_case(text: bytes, out_kind: str, tmp: Path) -> dict:
    """Exit codes of ``advise`` and ``run`` (``ran``: the scene was reached) on one case."""
    case = tmp / "case.toml"
    case.write_bytes(text)
    out, extra = tmp / "out", []
    if out_kind == "under a file":
        (tmp / "file").write_text("not a directory")
        out = tmp / "file" / "out"
    elif out_kind == "a file":
        out.write_text("not a directory")
    elif out_kind.startswith("not empty"):
        out.mkdir()
        (out / "old.txt").write_text("an earlier run")
        extra = ["--overwrite"] if out_kind.endswith("--overwrite") else []
    elif out_kind == "unwritable":
        out = Path("/proc/pastex-fuzz/out")      # refused even to root
    before = _tree(tmp)
    outcome = {}
    for command, argv in (("advise", ["--json"]),
                          ("run", ["--out", str(out), "--quiet", *extra])):
        try:
            outcome[command] = main([command, str(case), *argv])
        except WouldRun:
            outcome[command] = "ran"
        assert _tree(tmp) == before, f"{command} left something behind or removed something"
    return outcome


def _case_property(text, mutations, out_kind, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        capsys.readouterr()
        outcome = check_case(text, out_kind, Path(tmp))
    out = capsys.readouterr()
    event(f"advise exit {outcome['advise']}")     # --hypothesis-show-statistics
    assert outcome["advise"] in (0, 2) and outcome["run"] in ("ran", 2), outcome
    out_ok = out_kind in ("fresh", "not empty, --overwrite")
    # run goes on to the scene exactly when advise accepts the case and --out is usable
    assert (outcome["advise"] == 0 and out_ok) == (outcome["run"] == "ran"), (outcome, out.err)
    errors = [line for line in out.err.splitlines() if "error:" in line]
    if outcome["advise"] == 0:
        json.loads(out.out, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
        if not out_ok:
            assert len(errors) == 1 and errors[0].startswith("pastex run: error: --out ")
    else:
        assert len(errors) == 2 and errors[0].startswith("pastex advise: error: ")
        # the case is refused before --out is looked at
        assert errors[1] == errors[0].replace("pastex advise", "pastex run", 1)
        assert len(errors[0]) < 2000, "an error message prints a value in full"
        assert _names_something(errors[0], mutations), errors[0]
    if _must_refuse(text, mutations):
        assert outcome["advise"] == 2


RHEO = BASES["rheometer"]
CLASS_EXAMPLES = [
    (render(RHEO).encode() + b'title = "caf\xe9"\n', (("bytes", None),), "fresh"),
    (render({**RHEO, "lubrication": {"viscosity": 10**400}}).encode(),
     (("set", "lubrication.viscosity"),), "fresh"),
    (render({**RHEO, "bogus": Deep(3000)}).encode(), (("unknown", "bogus"),), "fresh"),
    (render({**RHEO, "lubrication": {"viscosity": 1e-308}}).encode(),
     (("set", "lubrication.viscosity"),), "fresh"),
    (render({**RHEO, "lubrication": {"h_min": 5e-324}}).encode(),
     (("set", "lubrication.h_min"),), "fresh"),
    (render({**RHEO, "particles": {"count": 2_000_000_000}}).encode(),
     (("set", "particles.count"),), "fresh"),
    (render({"scene": "extrusion", "die": {"depth": 1e25}}).encode(),
     (("set", "die.depth"),), "fresh"),
    (render({**RHEO, "lubrication": {"h_max": 1.0}}).encode(),
     (("set", "lubrication.h_max"),), "fresh"),
    (render({"scene": "extrusion", "run": {"duration": 1e50}}).encode(),
     (("set", "run.duration"),), "fresh"),
] + [(render(RHEO).encode(), (("set", "particles.count"),), kind)
     for kind in ("under a file", "a file", "not empty", "not empty, --overwrite", "unwritable")]


def _examples(cases):
    """Decorator: each of ``cases`` an explicit example (run first, whatever the profile)."""
    def decorate(test):
        for case in cases:
            test = example(inp=case)(test)
        return test
    return decorate


@CI
@given(inp=case_inputs())
@_examples(CLASS_EXAMPLES)
def test_case_files_exit_0_or_2_naming_the_key(no_simulation, capsys, inp):
    _case_property(*inp, capsys)


@pytest.mark.validation
@LONG
@given(inp=case_inputs())
def test_case_files_exit_0_or_2_naming_the_key_long(no_simulation, capsys, inp):
    _case_property(*inp, capsys)


# == CSVs for pastex bb fit ==================================================================
UNIT_SCALE = {"mm": 1e-3, "mm/s": 1e-3, "MPa": 1e6, "-": 1.0}
BB_HEADERS = {
    "axisymmetric": HEADER,
    "planar, dimensionless": "die_width [-],die_length [-],velocity [-],pressure [-],"
                             "barrel_width [-]",
}
PLAIN = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
CELL_TEXTS = ["1e308", "1e-308", "-1e308", "5e-324", "1e-101", "1e101", "1e100", "1e-100",
              "0", "-0", "-1", "1_000", "2_0", "\uff12", "\uff11\uff10", "\u0663", "1,5", "",
              " ", "nan", "inf", "-inf", "Infinity", "0x10", "1e", "--1", "1.2.3", "+.5", "5.",
              "1e+05", "\u00b2", "\u2155"]
CONTROL_CHARS = ["\0", "\x01", "\x1c", "\x0c", "\x0b", "\x7f", "\x85", "\u2028"]
EXTRA_COLUMNS = ["die_width [mm]", "die_size [mm]", "barrel_width [mm]", "barrel_diameter [mm]",
                 "P [MPa]", "notes", "temperature [C]"]
DUPLICATES = {"die_width [mm]", "die_size [mm]", "barrel_width [mm]", "barrel_diameter [mm]",
              "P [MPa]"}


def _units(header: str) -> list[str]:
    return [re.search(r"\[(.*)\]", h).group(1) for h in header.split(",")]


@st.composite
def csv_inputs(draw):
    """(header name, mutations, --model, --bootstrap): a good data set with a few changes."""
    base = draw(st.sampled_from(sorted(BB_HEADERS)))
    n_rows = len(good_rows())
    cell = st.tuples(st.just("cell"), st.integers(0, n_rows - 1), st.integers(0, 4),
                     st.one_of(st.sampled_from(CELL_TEXTS), st.text(max_size=6),
                               st.floats().map(repr)))
    kinds = st.one_of(
        cell, cell,
        st.tuples(st.just("scale"), st.integers(0, 4), st.integers(-330, 330)),
        st.tuples(st.just("equal"), st.sampled_from(["5", "0.2", "1e-3"])),
        st.tuples(st.just("extra"), st.integers(0, n_rows - 1),
                  st.sampled_from(["7", "x", "1e308", "0"])),
        st.tuples(st.just("column"), st.sampled_from(EXTRA_COLUMNS)),
        st.tuples(st.just("char"), st.booleans(), st.integers(0, 60),
                  st.sampled_from(CONTROL_CHARS)),
        st.tuples(st.just("bytes"), st.integers(0, 400), st.sampled_from([b"\xff", b"\xe9x"])),
        st.tuples(st.just("barrel"), st.integers(0, n_rows - 1), st.sampled_from([24.0, 50.0])),
        st.tuples(st.just("drop"), st.integers(0, 4)),
        st.tuples(st.just("rows"), st.integers(1, 6)),
    )
    mutations = tuple(draw(st.lists(kinds, min_size=1, max_size=3)))
    model = draw(st.sampled_from(["4", "6", "auto"]))
    bootstrap = draw(st.sampled_from(["0", "0", "0", "7"]))
    return base, mutations, model, bootstrap


def build_csv(base: str, mutations) -> tuple[bytes, bool, list]:
    """The CSV bytes, whether it must be refused, and the warnings it must carry if not."""
    header = BB_HEADERS[base].split(",")
    rows = [[repr(float(x)) for x in r] for r in good_rows()]
    units = _units(BB_HEADERS[base])
    refuse, warn = False, []
    chars, raw_bytes = [], []
    # fewer rows first, so that no change is made to a row that is then dropped
    for m in sorted(mutations, key=lambda m: m[0] != "rows"):
        kind = m[0]
        if kind == "cell" and m[1] < len(rows) and m[2] < len(header):
            _, i, j, text = m
            rows[i][j] = text.replace("\n", " ").replace("\r", " ")
        elif kind == "scale" and m[1] < len(header):
            _, j, k = m
            for r in rows:
                if PLAIN.fullmatch(r[j].strip()):
                    r[j] = repr(float(Decimal(r[j]) * Decimal(10) ** k))  # inf past the range
        elif kind == "equal" and any(h.startswith("pressure") for h in header):
            j = next(j for j, h in enumerate(header) if h.startswith("pressure"))
            for r in rows:
                r[j] = m[1]
            refuse = refuse or len(rows) > 1
        elif kind == "extra":
            if m[1] < len(rows):
                rows[m[1]].append(m[2])
                refuse = True
        elif kind == "column":
            header.append(m[1])
            units.append((_units(m[1]) or ["-"])[0] if "[" in m[1] else "-")
            for r in rows:
                r.append("30.0")
            if m[1] in DUPLICATES:
                refuse = True
            else:
                warn.append("ignored columns")
        elif kind == "char":
            chars.append(m[1:])
            refuse = True
        elif kind == "bytes":
            raw_bytes.append(m[1:])
            refuse = True
        elif kind == "barrel":
            j = next((j for j, h in enumerate(header) if h.startswith("barrel")), None)
            if j is not None and m[1] < len(rows):
                rows[m[1]][j] = repr(m[2])
                warn.append("barrel sizes")
        elif kind == "drop" and m[1] < len(header):
            j = m[1]
            del header[j], units[j]
            for r in rows:
                del r[j]
            refuse = True
        elif kind == "rows":
            rows = rows[:m[1]]
    refuse = refuse or _bad_cell(BB_HEADERS[base].split(","), header, units, rows)
    text = ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows)
    for in_header, at, char in chars:
        first = text.index("\n")
        at = min(at, first) if in_header else first + 1 + at % max(1, len(text) - first - 1)
        text = text[:at] + char + text[at:]
    data = text.encode()
    for at, b in raw_bytes:
        at = min(at, len(data))
        data = data[:at] + b + data[at:]
    return data, refuse, warn


def _bad_cell(columns, header, units, rows) -> bool:
    """Whether a cell of the data columns is not a plain number, or out of range in SI."""
    for j, name in enumerate(header):
        if name not in columns:
            continue    # an added column: refused or ignored as a whole
        for r in rows:
            text = r[j].strip()
            if not PLAIN.fullmatch(text):
                # a comma or a quote changes the cells; anything else is not a number
                if not ("," in text or '"' in text):
                    return True
            elif not _in_range(float(text) * UNIT_SCALE.get(units[j], 1.0)):
                return True
    return False


def _in_range(si: float) -> bool:
    return si == 0 or (math.isfinite(si) and 1e-100 <= abs(si) <= 1e100)


def _bb_property(base, mutations, model, bootstrap, capsys):
    data, refuse, warn = build_csv(base, mutations)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "d.csv"
        path.write_bytes(data)
        # --out only where the data must be refused: plots take a second, nothing may appear
        extra = ["--out", str(tmp / "fit")] if refuse else []
        capsys.readouterr()
        code = main(["bb", "fit", str(path), "--model", model, "--bootstrap", bootstrap,
                     "--json", *extra])
        out = capsys.readouterr()
        event(f"bb fit exit {code}")
        assert code in (0, 2), (code, out.err)
        if refuse:
            assert code == 2, f"accepted bad data:\n{data[:400]!r}\n{out.err}"
            assert sorted(p.name for p in tmp.iterdir()) == ["d.csv"]
    if code == 2:
        first = out.err.splitlines()[0]
        assert first.startswith("pastex bb: error: d.csv") or first.startswith(
            "pastex bb: error: cannot read data file"), first
        assert len(first) < 2000
    else:
        result = json.loads(out.out, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
        for fragment in warn:
            assert any(fragment in w for w in result["warnings"]), (fragment, result["warnings"])


BB_CLASS_EXAMPLES = [
    ("axisymmetric", (("cell", 0, 3, "1e308"),), "4", "0"),
    ("axisymmetric", (("cell", 2, 2, "1e-308"),), "6", "0"),
    ("axisymmetric", (("equal", "5"),), "4", "0"),
    ("axisymmetric", (("scale", 3, 300),), "auto", "0"),
    ("axisymmetric", (("cell", 3, 0, "1_000"),), "4", "0"),
    ("axisymmetric", (("cell", 1, 2, "\uff12"),), "4", "0"),
    ("axisymmetric", (("extra", 6, "7"),), "4", "0"),
    ("axisymmetric", (("column", "die_size [mm]"),), "4", "0"),
    ("axisymmetric", (("char", True, 30, "\0"),), "4", "0"),
    ("axisymmetric", (("barrel", 4, 24.0),), "4", "0"),
    ("planar, dimensionless", (("column", "barrel_diameter [mm]"),), "4", "0"),
]


@CI
@given(inp=csv_inputs())
@_examples(BB_CLASS_EXAMPLES)
def test_bb_csvs_exit_0_or_2_naming_the_column_or_line(capsys, inp):
    _bb_property(*inp, capsys)


@pytest.mark.validation
@LONG
@given(inp=csv_inputs())
def test_bb_csvs_exit_0_or_2_naming_the_column_or_line_long(capsys, inp):
    _bb_property(*inp, capsys)
