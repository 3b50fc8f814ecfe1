"""Fuzzing the CLI (issue 12): mutated spec text and random command lines.

Spec text: the bundled examples with lines deleted or duplicated, numbers replaced by random
ones (huge, tiny, negative, zero, malformed), dynamics replaced by random expressions of a
small grammar or by garbage, and a few hostile lines inserted.  Command lines: random flags
and values for every command.  Asserted every time: the exit status is 0, 1, 2 or 3; no
traceback on stderr; exit 1 only with a refuted obligation in the output; exit 2 with ONE
line on stderr and nothing on stdout.  Runs in-process (:func:`symabs.cli.main.main` with
captured streams) except for a handful of subprocess cases.  No wall-time assertions; a
SIGALRM hang guard only.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symabs.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = [
    ROOT / "examples" / n
    for n in ("paper_section6.toml", "section6_corollary.toml", "paper_example22.toml")
]
EXAMPLES += sorted((ROOT / "examples" / "errata").glob("*.toml"))
TEXTS = [p.read_text(encoding="utf-8") for p in EXAMPLES]
WORK = Path(tempfile.mkdtemp(prefix="symabs_fuzz_"))
(WORK / "afile").write_text("x")
(WORK / "adir").mkdir(exist_ok=True)
HANG_GUARD_S = 300
FUZZ = settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# -- spec text --------------------------------------------------------------------------------
NUMBERS = st.one_of(
    st.integers(-(10**6), 10**6).map(str),
    st.tuples(st.integers(-50, 50), st.integers(-3, 60)).map(lambda t: f'"{t[0]}/{t[1]}"'),
    st.sampled_from(
        [
            "0",
            "-1",
            "0.0",
            "-0.5",
            "1e400",
            "1e-400",
            "1e300",
            "-1e300",
            "1e-300",
            "1e-50",
            "1e100000",
            "1e-100000",
            '"1e999999999"',
            '"1/0"',
            '"3/7"',
            '"-2/5"',
            "nan",
            "inf",
            '"abc"',
            "1" * 60,
            "1" * 4400,
            "0." + "3" * 1200,
            "true",
            '""',
            "[1, 2]",
            "{}",
            "1000000000",
            "2",
            "1",
            "3",
        ]
    ),
)
ATOMS = st.sampled_from(
    [
        "x1",
        "x2",
        "x3",
        "x4",
        "x1[0]",
        "x2[1]",
        "x1[5]",
        "x1[True]",
        "rho",
        "pi",
        "e",
        "0",
        "1",
        "2.5",
        "1e300",
        "1e-300",
        "1e400",
        "[1, 2]",
        "[x1[0], 0]",
        "zz",
    ]
)
EXPRESSIONS = st.recursive(
    ATOMS,
    lambda c: st.one_of(
        st.tuples(c, st.sampled_from(["+", "-", "*", "/", "**"]), c).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"
        ),
        st.tuples(
            st.sampled_from(
                ["sin", "cos", "exp", "log", "sqrt", "tanh", "atan", "abs", "norm", "open"]
            ),
            c,
        ).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(st.sampled_from(["sat", "dot", "min", "max"]), c, c).map(
            lambda t: f"{t[0]}({t[1]}, {t[2]})"
        ),
        c.map(lambda x: f"-{x}"),
    ),
    max_leaves=6,
)
GARBAGE = st.text(st.characters(codec="utf-8", exclude_characters='"\\\n\r'), max_size=40)
HOSTILE_LINES = st.sampled_from(
    [
        "m = 1000000000",
        'zeta = "corollary"',
        'zeta = "optimal"',
        "[extra]",
        "sin = 3",
        "dt = 0",
        "dmax = 0",
        'dt = "1/100000"',
        "dimension = 9",
        "workspace = [[0, 0], [1, 1]]",
        "horizon = 1e6",
        "exogenous = { 1 = [0, 0], 2 = [0, 0], 3 = [0, 0], 4 = [0, 0] }",
        "vmax = 100",
        "M = 1e-300",
        "L1 = 1e300",
        "x = [[[[[[[[[[[[[[1]]]]]]]]]]]]]]",
        "[design]",
        "[bounds]",
        "5 = { neighbors = [5] }",
        "cbar = 1",
    ]
)
NUMBER_RE = re.compile(r'(?<![\w."/\[])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w."])|"-?\d+/\d+"')
DYN_RE = re.compile(r'dynamics = "([^"]*)"')


@st.composite
def mutated_specs(draw) -> str:
    """A bundled example after 1-3 random mutations."""
    text = draw(st.sampled_from(TEXTS))
    for _ in range(draw(st.integers(1, 3))):
        lines = text.split("\n")
        op = draw(
            st.sampled_from(["delete", "duplicate", "number", "number", "dynamics", "insert"])
        )
        k = draw(st.integers(0, len(lines) - 1))
        if op == "delete":
            del lines[k]
        elif op == "duplicate":
            lines.insert(k, lines[k])
        elif op == "insert":
            lines.insert(k, draw(HOSTILE_LINES))
        elif op == "number":
            hits = list(NUMBER_RE.finditer(text))
            if hits:
                h = hits[draw(st.integers(0, len(hits) - 1))]
                text = text[: h.start()] + draw(NUMBERS) + text[h.end() :]
                continue
        else:
            hits = list(DYN_RE.finditer(text))
            if hits:
                h = hits[draw(st.integers(0, len(hits) - 1))]
                new = draw(st.one_of(EXPRESSIONS, EXPRESSIONS, GARBAGE))
                text = text[: h.start(1)] + new + text[h.end(1) :]
                continue
        text = "\n".join(lines)
    return text


# -- running and the invariants -----------------------------------------------------------
class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang(f"no answer within the {HANG_GUARD_S} s hang guard")


def cli(argv: list[str]) -> tuple[int, str, str]:
    """``symabs ARGV`` in-process with captured streams, under the SIGALRM hang guard."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_GUARD_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue()


def check(argv: list[str], code: int, out: str, err: str) -> None:
    """The invariants of every answer of the CLI."""
    where = f"{argv}: exit {code}; stderr {err[-800:]!r}"
    assert code in (0, 1, 2, 3), where
    assert "Traceback" not in err, where
    if code == 2:
        assert len(err.splitlines()) == 1 and " error: " in err, where
        assert out == "", where
        return
    if code == 1 and argv[0] == "verify" and "--json" in argv:
        statuses = [o["status"] for o in json.loads(out)["obligations"]]
        assert "refuted" in statuses, where
    elif code == 1:
        assert "refuted" in out or "DISAGREES" in out or "disagrees" in out, where


@pytest.mark.slow
@settings(FUZZ, max_examples=30)
@given(text=mutated_specs())
def test_fuzz_spec_text(text):
    path = WORK / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    argv = ["verify", "--json", "--no-falsify", str(path)]
    check(argv, *cli(argv))


# -- command lines ------------------------------------------------------------------------
SPEC_PATHS = st.sampled_from(
    [
        str(EXAMPLES[0]),
        str(EXAMPLES[2]),
        str(WORK / "adir"),
        str(WORK / "missing.toml"),
        "/dev/null",
        "",
    ]
)
OUT_PATHS = st.sampled_from(
    [
        str(WORK / "nodir" / "x.png"),
        str(WORK / "adir"),
        str(WORK / "afile" / "sub"),
        str(WORK / "x.xyz"),
        "",
    ]
)
INTS = st.one_of(
    st.integers(-3, 40).map(str),
    st.sampled_from(["0", "-1", "1000000000", str(2**64), "1e9", "abc", "", "3.5"]),
)


@st.composite
def command_lines(draw) -> list[str]:
    cmd = draw(
        st.sampled_from(
            ["verify", "verify", "neighbors", "formulas", "post", "table", "run", "bogus"]
        )
    )
    argv = [cmd]
    if cmd == "formulas":
        if draw(st.booleans()):
            argv += ["--m", draw(st.sampled_from(["-1", "0", "1", "3", "61", "1000000", "x"]))]
        else:
            argv += [
                "--constraints",
                *draw(st.sampled_from([[], ["--theorem", "5.5"], ["--theorem", "9.9"]])),
            ]
        if draw(st.booleans()):
            argv.append(draw(SPEC_PATHS))
        argv += draw(
            st.sampled_from(
                [[], ["--json"], ["--latex"], ["--json", "--latex"], ["--plot", draw(OUT_PATHS)]]
            )
        )
        return argv
    argv.append(draw(SPEC_PATHS))
    if cmd in ("neighbors", "post", "table"):
        argv += ["--agent", draw(st.sampled_from(["1", "3", "99", ""]))]
    if cmd == "neighbors":
        argv += ["--m", draw(INTS)]
    if cmd == "post":
        argv += [
            "--cells",
            *draw(
                st.lists(
                    st.sampled_from(["3,4", "5,6", "0,70", "a,b", "1"]), min_size=1, max_size=4
                )
            ),
        ]
    if cmd == "table":  # always with a bad output path: a valid table takes seconds
        argv += [draw(st.sampled_from(["--dot", "--export"])), draw(OUT_PATHS)]
    if cmd == "run":  # always with a bad --out: a valid run takes seconds
        argv += [
            "--out",
            draw(st.sampled_from(["", str(WORK / "afile"), str(WORK / "afile" / "sub")])),
        ]
    if cmd == "verify":
        argv += ["--no-falsify"] if draw(st.booleans()) else ["--samples", "4", "--steps", "4"]
        for flag in draw(
            st.lists(
                st.sampled_from(
                    ["--samples", "--steps", "--seed", "--width", "--plot", "--budget", "--json"]
                ),
                max_size=3,
                unique=True,
            )
        ):
            if flag == "--json":
                argv.append(flag)
            elif flag == "--plot":
                argv += [flag, draw(OUT_PATHS)]
            elif flag == "--width":
                argv += [flag, draw(st.sampled_from(["0", "1e-3", "1", "nan", "-1e-9"]))]
            elif flag == "--budget":
                argv += [flag, draw(st.sampled_from(["0", "-1", "1e9", "x"]))]
            else:
                argv += [flag, draw(INTS)]
    return argv


@settings(FUZZ, max_examples=40)
@given(argv=command_lines())
def test_fuzz_command_lines(argv):
    check(argv, *cli(argv))


# -- a handful through the real entry point -------------------------------------------------
SUBPROCESS_CASES = [
    ["verify", "--json", "--no-falsify", str(ROOT / "tests" / "specs" / "tb_latin1.toml")],
    ["verify", "--no-falsify", str(ROOT / "tests" / "specs" / "hang_M_huge_exponent.toml")],
    ["verify", str(EXAMPLES[0]), "--seed", "-1"],
    [
        "neighbors",
        str(ROOT / "tests" / "specs" / "oom_m_1e9.toml"),
        "--agent",
        "1",
        "--m",
        "1000000000",
    ],
    ["formulas", "--m", "1000000"],
    ["table", str(EXAMPLES[0]), "--agent", "1", "--export", str(WORK / "adir")],
]


@pytest.mark.parametrize("argv", SUBPROCESS_CASES, ids=[" ".join(a[:2]) for a in SUBPROCESS_CASES])
def test_subprocess_cases(argv):
    r = subprocess.run(
        [sys.executable, "-m", "symabs.cli.main", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=HANG_GUARD_S,
    )
    check(argv, r.returncode, r.stdout, r.stderr)
