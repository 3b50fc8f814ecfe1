"""``symabs run``: the main job on a spec (verify, build, reach, closed loop, report and
figures), a thin layer over :func:`symabs.apps.main_job.run_job`."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from ..core.errors import BadArgument, SpecError
from .commands import (
    _budget_flag,
    _check_agent_work,
    _check_falsifier,
    _check_integration,
    _grid_or_refusal,
    _limit,
)
from .network import add_trust_store, check_trust_flag, open_cli_store
from .output import check_out_dir, json_text, write_file
from .output import say as _say

__all__ = ["cmd_run", "register"]


def _check_run_steps(spec: Any, D: Any, compared: list | None, factor: float) -> None:
    """floor(horizon / dt) steps for the spec's design ``D`` and, with the comparison, for
    the tool-chosen designs of m = 1 and the spec's m (``compared``,
    :func:`symabs.apps.main_job.comparison_designs`; one the theorems cannot give is
    reported by run, not checked here)."""

    from ..core.errors import SymabsError
    from ..core.exact import fraction_str
    from ..spec.model import budget_refusal

    if spec.scenario is None:  # the default scenario runs 4 steps
        return
    designs = [("the spec's design", D)]
    designs += [
        (f"the tool-chosen design of m = {m}", d)
        for m, d in compared or ()
        if not isinstance(d, SymabsError)
    ]
    limit, h = _limit("run_steps", factor), spec.scenario.horizon
    for name, d in designs:
        steps = math.floor(h / d.dt)
        if steps > limit:
            raise budget_refusal(
                "scenario.horizon",
                fraction_str(h),
                f"simulating floor(horizon / dt) steps of {name} (dt = {fraction_str(d.dt)})",
                steps,
                limit,
                "steps",
                hint="raise it with --budget, or --no-compare",
            )


def _load_matplotlib() -> None:
    """Import the figures' library (about 0.5 s) while ``run``'s child works: the child that
    draws control.png is then forked with it loaded."""
    from ..plot import new_figure

    try:
        new_figure()
    except ImportError as exc:  # installed but broken
        raise _broken_matplotlib(str(exc)) from None


def _broken_matplotlib(why: str) -> BadArgument:
    return BadArgument(
        "--out", None, f"symabs run draws figures: matplotlib does not import ({why})"
    )


def _control_figure(job: tuple) -> Path:
    """control.png of ``symabs run`` (a module-level function: it may run in a child)."""
    from ..plot import control_bounds_figure

    control_bounds_figure(*job)  # the Figure stays in the child: only the path comes back
    return Path(job[1])


def _figures(job: Any, out: Path) -> None:
    """figure.png and control.png of ``run``, two cores (control.png in a forked child when
    there is one); drawn under temporary names and renamed once both are complete, so a
    failure leaves neither."""
    from ..core.scheduling import Background
    from ..plot import section6_figure

    tmp = {name: out / f".{name}.partial.png" for name in ("figure", "control")}
    for path in tmp.values():  # left by a run killed while drawing
        path.unlink(missing_ok=True)
    second = Background(_control_figure, (job.certificate, tmp["control"]))
    try:
        section6_figure(job.panels, tmp["figure"])
        second.result()
        for name, path in tmp.items():
            os.replace(path, out / f"{name}.png")
    finally:
        second.cancel()
        for path in tmp.values():
            path.unlink(missing_ok=True)


class _Drawer:
    """figure.png and control.png of ``run`` drawn by a forked child that imports matplotlib
    (about 0.3-0.5 s) while the job runs, so that the job's own process never loads it
    (issue 27 item 3): the child gets the certificate as soon as verification lets the job go
    on (:func:`symabs.apps.main_job.run_job`'s ``verified``) and draws control.png while the
    scenarios run, then each panel of figure.png as the job has it (:meth:`panel`: drawn
    while the next design is computed), and saves figure.png once the last one arrives
    (:meth:`finish` waits for both figures).  It draws into a private
    temporary directory; both figures are complete before either replaces its file in the
    output directory (:func:`~symabs.cli.output.replace_file`), so a failure leaves neither
    and nothing is created before the job's end.  Where no child can be forked (one core, no
    ``fork``, or a :class:`Background` that runs in process) :attr:`forked` is false and the
    caller draws in process (:func:`_figures`)."""

    def __init__(self, out: Path) -> None:
        import multiprocessing
        import tempfile

        from ..core import scheduling

        self.out, self.bg, self.send, self.dir = out, None, None, None
        if "fork" not in multiprocessing.get_all_start_methods() or scheduling.cores() < 2:
            return
        self.dir = Path(tempfile.mkdtemp(prefix="symabs-run-figures-"))
        recv, send = multiprocessing.get_context("fork").Pipe(duplex=False)
        bg = scheduling.Background(_draw_when_sent, (recv, self.dir, os.getpid()))
        recv.close()  # the child holds the reading end
        if getattr(bg, "forked", False):
            self.bg, self.send = bg, send
        else:  # ran in process (it returned at once): nothing to send to
            send.close()

    @property
    def forked(self) -> bool:
        return self.bg is not None

    def certificate(self, cert: Any) -> None:
        """Send the certificate (control.png); a reader thread in the child takes it."""
        self._send(cert)

    def panel(self, k: int, count: int, title: str, result: Any) -> None:
        """Send panel ``k`` of ``count`` of figure.png as soon as the job has it
        (:func:`symabs.apps.main_job.run_job`'s ``panel``): the child draws it while the
        next design is computed."""
        self._send((k, count, title, result))

    def finish(self) -> bool:
        """Wait for both figures (every panel was sent by :meth:`panel`): True when both
        are drawn, False when the child was lost (the caller then draws in process); the
        error of a matplotlib that does not import, or of the drawing, is raised here
        (nothing is written yet)."""
        if self.bg is None:
            return False
        failed = self.bg.result()  # the child's answer, or the error it raised
        if failed is not None:  # installed but broken
            raise _broken_matplotlib(failed)
        assert self.dir is not None
        return all((self.dir / name).is_file() for name in _FIGURES)  # else redone in process

    def place(self) -> None:
        """Put the figures :meth:`finish` waited for into the output directory."""
        from .output import replace_file

        assert self.dir is not None
        for name in _FIGURES:
            replace_file(self.out / name, _copy_of(self.dir / name))

    def _send(self, obj: Any) -> None:
        """Send ``obj`` to the child.  A child that has ended closed its end (e.g. matplotlib
        did not import: its answer says why, read by :meth:`finish`); anything else that
        stops the message (an object that does not pickle) ends the child, and the figures
        are drawn in process."""
        if self.send is None:
            return
        try:
            self.send.send(obj)
        except BrokenPipeError:  # the child is gone: its answer says why
            pass
        except Exception:  # the message did not go: the child would wait for it forever
            self.close()

    def close(self) -> None:
        """End the child (if still running) and remove its directory."""
        import shutil

        if self.bg is not None:
            self.bg.cancel()
        if self.send is not None:
            self.send.close()
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)
        self.bg = self.send = self.dir = None


_FIGURES = ("control.png", "figure.png")  #: what :class:`_Drawer` draws, in this order


def _copy_of(src: Path) -> Any:
    """A writer for :func:`~symabs.cli.output.replace_file`: the bytes of ``src``."""

    def write(p: Path) -> None:
        p.write_bytes(src.read_bytes())

    return write


def _draw_when_sent(job: tuple) -> str | None:
    """The body of :class:`_Drawer`'s child: import matplotlib, then draw control.png from
    the first object received (the certificate) and figure.png panel by panel from the
    next ones (``(k, count, title, result)``, :class:`symabs.plot.section6.Section6Figure`);
    returns None, or the error of a matplotlib that does not import.  Run in process (a
    Background that does not fork) it returns None at once: nothing will be sent."""
    import queue
    import threading

    recv, where, parent = job
    if os.getpid() == parent:
        return None
    got: queue.Queue = queue.Queue()
    threading.Thread(target=_receive, args=(recv, got), daemon=True).start()
    from ..plot import control_bounds_figure, new_figure
    from ..plot.section6 import Section6Figure

    try:
        new_figure()  # imports matplotlib
    except ImportError as exc:  # installed but broken
        return str(exc)

    control_bounds_figure(_next(got), where / "control.png")
    k, count, title, r = _next(got)
    fig = Section6Figure(count, r.design.required_grid().dimension)
    for _ in range(count):
        fig.panel(k, title, r)
        if len(fig.drawn) < count:
            k, _, title, r = _next(got)
    fig.save(where / "figure.png")
    return None


def _receive(conn: Any, into: Any) -> None:
    """Read objects from ``conn`` into the queue ``into`` until the parent closes it (an
    EOF: None)."""
    while True:
        try:
            into.put(conn.recv())
        except (EOFError, OSError):
            into.put(None)
            return


def _next(got: Any) -> Any:
    value = got.get()
    if value is None:  # the parent went away
        raise EOFError("symabs run: the job ended before its figures were sent")
    return value


def _quiet(text: str) -> None:
    """``run --quiet``: no stage lines on stderr (errors and the summary stay)."""


def _scenario_note(sc: Any) -> str:
    """What ``run`` simulates when the spec has no ``[scenario]``
    (:func:`symabs.apps.main_job.default_scenario`)."""
    from ..core.exact import fraction_str

    ids = list(sc.initial)
    shown = ", ".join(
        f"{i} = [{', '.join(f'{float(x):.4g}' for x in sc.initial[i])}]" for i in ids[:20]
    )
    more = f", ... ({len(ids):,} agents)" if len(ids) > 20 else ""
    return (
        "no [scenario] in the spec: run simulates the agents starting on a circle around the "
        f"workspace centre (a third of its smallest side), horizon {fraction_str(sc.horizon)}, "
        f"no exogenous agent, no plan agent; initial {shown}{more} (add a [scenario] section "
        "to choose: docs/spec.md)"
    )


def _designs_within_budget(spec: Any, args: argparse.Namespace) -> tuple[Any, list | None]:
    """The spec's design and, unless ``--no-compare``, the comparison designs
    (:func:`symabs.apps.main_job.comparison_designs`, derived once: the job runs them), after
    every budget of ``run`` (agents' work, the falsifier, the grid, the integration, the
    simulated steps): a refusal before any work."""
    from ..apps.main_job import comparison_designs
    from ..theory.design import design

    _check_agent_work(spec, args.budget)
    _check_falsifier(spec, 16, 16, args.budget)
    D = design(spec)
    _grid_or_refusal(D)
    _check_integration(D)
    compared = None if args.no_compare else comparison_designs(spec)
    _check_run_steps(spec, D, compared, args.budget)
    return D, compared


def cmd_run(args: argparse.Namespace) -> int:
    """``symabs run``; a SIGTERM ends it with status 143 (:func:`symabs.cli.main.main` turns
    it into an exception), so that its children are ended and its temporary figures removed
    (``finally`` blocks run)."""
    import importlib.util

    from ..apps.main_job import run_job
    from ..spec.parse import load_spec

    say = _quiet if args.quiet else _say
    out = check_out_dir(args.out, files=("report.json", "figure.png", "control.png"))
    draw = getattr(args, "figures", "png") != "none"
    if draw and importlib.util.find_spec("matplotlib") is None:
        raise BadArgument(
            "--figures",
            args.figures,
            "symabs run draws figures: needs matplotlib (pip install 'symabs[plot]'), "
            "or --figures none",
        )
    spec = load_spec(args.spec)
    if spec.system is not None and spec.system.workspace is None:
        raise SpecError("system.workspace", None, "symabs run needs a workspace")
    spec.require("system", "bounds", "design", "dynamics")
    chosen = None
    if spec.scenario is None:  # run simulates a scenario of its own: say which
        from ..apps.main_job import default_scenario

        spec = default_scenario(spec)
        chosen = _scenario_note(spec.scenario)  # printed with the summary: not on a refusal
    D, compared = _designs_within_budget(spec, args)
    store = None
    check_trust_flag(args)
    if args.store is not None:
        store = open_cli_store(args)
        store.check_spec(spec)
    drawer = _Drawer(out) if draw else None
    try:
        forked = drawer is not None and drawer.forked
        job = run_job(
            spec,
            compare=not args.no_compare,
            force=args.force,
            progress=say,
            store=store,
            prepare=_load_matplotlib if draw and not forked else None,
            derived=D,
            verified=drawer.certificate if drawer is not None and forked else None,
            panel=drawer.panel if drawer is not None and forked else None,
            compared=compared,
        )
        in_child = bool(job.panels) and drawer is not None and forked and drawer.finish()
        out.mkdir(parents=True, exist_ok=True)
        job.report["spec"] = args.spec
        if chosen is not None:
            job.report["scenario_chosen_by_the_tool"] = chosen
        if in_child and drawer is not None:
            drawer.place()
        elif job.panels and draw:
            _figures(job, out)
        else:  # no figures, or a report of verify only: earlier figures would not belong to it
            for name in ("figure.png", "control.png"):
                (out / name).unlink(missing_ok=True)
    finally:
        if drawer is not None:
            drawer.close()
    write_file(out / "report.json", json_text(job.report))  # never through a planted symlink
    drawn = ", figure.png and control.png" if job.panels and draw else ""
    say(f"wrote {out / 'report.json'}{drawn}")
    if not job.panels:
        say("verification refuted an obligation: the report holds verify only")
    print("\n".join(([chosen] if chosen else []) + job.summary()))
    return int(job.exit_code)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` to the CLI."""
    q = sub.add_parser("run", help="the main job: verify, build, reach, closed loop, report")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--out", default="out", help="the output directory (default: out)")
    q.add_argument("--force", action="store_true", help="go on despite violated declared bounds")
    q.add_argument("--no-compare", action="store_true", help="skip the m = 1 / m comparison")
    q.add_argument("--store", metavar="DIR", help="read TS_i from a store (table --store)")
    add_trust_store(q)
    q.add_argument("--quiet", action="store_true", help="no stage lines on stderr")
    q.add_argument(
        "--figures",
        choices=("none", "png", "all"),
        default="png",
        help="png (default) and all: figure.png and control.png; none: the report only",
    )
    _budget_flag(q)
    q.set_defaults(func=cmd_run)
