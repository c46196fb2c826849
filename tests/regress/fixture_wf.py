"""A tiny text workflow for the harness tests (tests/regress/test_harness.py): instant tasks, two checks.

Per character:  rx_base(drawing) -> rx_stage -> rx_check_stage      (metric `score`, higher is better)
                 rx_base          -> rx_other -> rx_check_other      (metric `q`, lower is better)
"""

from __future__ import annotations

import json
from pathlib import Path

from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.task import Field, Params, TaskContext, task
from spinup.workflow import Workflow
from workflows.regress import Check

TASKS = {t: __name__ for t in ("rx_base", "rx_stage", "rx_other", "rx_check_stage", "rx_check_other")}


class BaseParams(Params):
    value: float = Field(1.0, description="the base number, count")


class StageParams(Params):
    shift: float = Field(0.0, description="added to the score, count")


class OtherParams(Params):
    q: float = Field(1.0, description="the other metric, count")
    pad: str = Field("", description="bytes that change the output but not the metric")


class NoParams(Params):
    pass


@task(params=BaseParams, inputs=("src",), outputs=("value.json",))
def rx_base(ctx: TaskContext, params: BaseParams, src: Path) -> None:
    (ctx.out / "value.json").write_text(json.dumps({"v": params.value, "text": src.read_text()}))


@task(params=StageParams, inputs=("base",), outputs=("out.json",))
def rx_stage(ctx: TaskContext, params: StageParams, base: Path) -> None:
    v = json.loads((base / "value.json").read_text())["v"]
    (ctx.out / "out.json").write_text(json.dumps({"score": v + params.shift}))


@task(params=OtherParams, inputs=("base",), outputs=("other.json",))
def rx_other(ctx: TaskContext, params: OtherParams, base: Path) -> None:
    src = json.loads((base / "value.json").read_text())["text"]
    (ctx.out / "other.json").write_text(json.dumps({"q": params.q, "pad": params.pad, "of": src}))


@task(params=NoParams, inputs=("stage",), outputs=("metrics.json",))
def rx_check_stage(ctx: TaskContext, params: NoParams, stage: Path) -> None:
    (ctx.out / "metrics.json").write_text((stage / "out.json").read_text())


@task(params=NoParams, inputs=("other",), outputs=("metrics.json",))
def rx_check_other(ctx: TaskContext, params: NoParams, other: Path) -> None:
    (ctx.out / "metrics.json").write_text(json.dumps({"q": json.loads((other / "other.json").read_text())["q"]}))


CHECKS = (
    Check("rx_check_stage", "metrics.json", "score", "rx_stage", "higher", 0.1),
    Check("rx_check_other", "metrics.json", "q", "rx_other", "lower", 0.1),
)


def build(job: Job) -> Graph:
    g = Graph()
    for i, ch in enumerate(job.characters):
        b = g.add("rx_base", ch.name, job.params_for("rx_base", ch.params),
                  src=Source(ch.drawing, f"characters[{i}].drawing"))
        s = g.add("rx_stage", ch.name, job.params_for("rx_stage", ch.params), base=b)
        o = g.add("rx_other", ch.name, job.params_for("rx_other", ch.params), base=b)
        g.target(ch.name, [g.add("rx_check_stage", ch.name, NoParams(), stage=s),
                           g.add("rx_check_other", ch.name, NoParams(), other=o)])
    return g


WORKFLOW = Workflow(build, tasks=TASKS, input_kinds={})  # text files stand in for drawings
