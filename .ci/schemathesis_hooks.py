"""schemathesis hooks of .ci/schemathesis.sh (loaded through .ci/schemathesis.toml).

api/openapi.yaml is the contract of every claydem server; the one the script starts also has
its own limits (`--max-particles`, `--max-stages`, `--max-steps-per-stage`, `--queue-capacity`),
which a static document cannot state. Two hooks bring them in, read from the same environment
variables as the server:

* `before_load_schema` adds this server's limits to the schema schemathesis loads, as far as
  JSON Schema can state them, and never stricter than the server: a body invalid for the
  narrowed schema is one the server refuses (422 naming the field and the `limit`), so negative
  cases stay negative. The sum of stages, loading + unloading, is left to the server, which
  answers 422 to a positive case over it (JSON Schema cannot add two lengths without one
  branch per split, which multiplies the cases of the coverage phase).
* `map_case` keeps the DEM jobs of positive cases short: it caps `solver.max_steps_per_stage`
  (the contract allows up to 1e9 steps per stage, the server up to `--max-steps-per-stage`,
  and a stage of 50 000 steps, the default, takes seconds even on 20 plates), so the single
  worker drains the queue during the run instead of spending it on one job. Theory jobs and
  negative cases are left as generated. It also points the positive cancel cases of the
  examples, coverage and fuzzing phases at a job it queues itself, just before the first of
  them: a DEM run of 20 plates at the default budget (about a minute), so it is still queued
  or running when it is cancelled (200, or 202 while it winds down); the cases after that meet
  a cancelled job (409). Generated ids are all 404, and a stateful scenario's own job (whose id
  its link supplies, left alone here) has mostly finished by the time it is cancelled (409), so
  without it a run could end without a single cancel that stopped a job.
"""

import json
import os
import urllib.error
import urllib.request

import schemathesis
from schemathesis import GenerationMode
from schemathesis.generation.meta import TestPhase

MAX_PARTICLES = int(os.environ["CLAYDEM_MAX_PARTICLES"])
MAX_STAGES = int(os.environ["CLAYDEM_MAX_STAGES"])
MAX_STEPS_PER_STAGE = int(os.environ["CLAYDEM_MAX_STEPS_PER_STAGE"])
QUEUE_CAPACITY = int(os.environ["CLAYDEM_QUEUE_CAPACITY"])
URL = os.environ["CLAYDEM_URL"]
TOKEN = os.environ["CLAYDEM_TOKEN"]
# Step budget of a stage in the positive DEM jobs this run submits.
MAX_STEPS = min(int(os.environ.get("SCHEMATHESIS_MAX_STEPS_PER_STAGE", "20")), MAX_STEPS_PER_STAGE)

# The spec's defaults (src/dem/spec.rs) that the limits apply to when a field is absent.
DEFAULT_PARTICLES = 200
DEFAULT_LOADING_STAGES = 8
DEFAULT_UNLOADING_STAGES = 5
DEFAULT_STEPS_PER_STAGE = 50_000


@schemathesis.hook
def before_load_schema(ctx, raw_schema):
    schemas = raw_schema["components"]["schemas"]

    spec = schemas["JobSpec"]

    def cap(section, field, limit, default):
        """At most `limit` in spec.section.field; when the field's default is over it, the field
        is required (and so the section holding it)."""
        holder = spec["properties"][section]
        prop = holder["properties"][field]
        prop["maximum"] = min(prop["maximum"], limit)
        if default > limit:
            holder.setdefault("required", []).append(field)
            spec.setdefault("required", []).append(section)

    cap("sample", "particles", MAX_PARTICLES, DEFAULT_PARTICLES)
    # At most MAX_STAGES stages in all, loading + unloading, an absent list counting as its
    # default: each list alone is at most that (there is at least one loading stage), and the
    # whole loading section is required when the default programme is over it. The sum itself
    # (a cross-field rule JSON Schema cannot state) is left to the server: a positive case over
    # it is refused with 422, as documented.
    loading = spec["properties"]["loading"]["properties"]
    loading["stages_kpa"]["maxItems"] = min(loading["stages_kpa"]["maxItems"], MAX_STAGES)
    loading["unloading_kpa"]["maxItems"] = min(loading["unloading_kpa"]["maxItems"], MAX_STAGES - 1)
    if DEFAULT_LOADING_STAGES + DEFAULT_UNLOADING_STAGES > MAX_STAGES:
        spec.setdefault("required", []).append("loading")
    cap("solver", "max_steps_per_stage", MAX_STEPS_PER_STAGE, DEFAULT_STEPS_PER_STAGE)

    # A sweep without a base runs `{}`, which the limits may refuse; and its runs, fractions ×
    # seeds, must fit the queue: one branch per largest number of fractions, over the seeds
    # that allow it (the first branch also holds a sweep without seeds, which runs one).
    sweep = schemas["SweepRequest"]
    if (
        DEFAULT_PARTICLES > MAX_PARTICLES
        or DEFAULT_LOADING_STAGES + DEFAULT_UNLOADING_STAGES > MAX_STAGES
        or DEFAULT_STEPS_PER_STAGE > MAX_STEPS_PER_STAGE
    ):
        sweep["required"].append("base")
    seeds_by_fractions = {}
    for n in range(1, min(sweep["properties"]["seeds"]["maximum"], QUEUE_CAPACITY) + 1):
        seeds_by_fractions.setdefault(QUEUE_CAPACITY // n, []).append(n)
    sweep["anyOf"] = [
        {
            **({"required": ["seeds"]} if seeds[0] > 1 else {}),
            "properties": {
                "seeds": {"minimum": seeds[0], "maximum": seeds[-1]},
                "montmorillonite_fractions": {"maxItems": fractions},
            },
        }
        for fractions, seeds in seeds_by_fractions.items()
    ]

    # A prediction's spec is checked against the same limits (its stages are the default 13,
    # its step budget the default 50 000 unless `solver.max_steps_per_stage` is given, which
    # the document lists no parameter for).
    predict = raw_schema["paths"]["/api/predict"]["get"]
    for parameter in predict["parameters"]:
        if parameter["name"] == "particles":
            schema = parameter["schema"]
            schema["maximum"] = min(schema["maximum"], MAX_PARTICLES)
            if DEFAULT_PARTICLES > MAX_PARTICLES:
                parameter["required"] = True
    assert DEFAULT_LOADING_STAGES + DEFAULT_UNLOADING_STAGES <= MAX_STAGES, (
        "with fewer than 13 stages allowed no prediction is ever answered: raise --max-stages"
    )
    assert DEFAULT_STEPS_PER_STAGE <= MAX_STEPS_PER_STAGE, (
        "with fewer than 50 000 steps per stage allowed a prediction as the document describes it "
        "is refused: raise --max-steps-per-stage"
    )


def _short(spec):
    """A positive DEM spec with at most MAX_STEPS steps per stage."""
    if not isinstance(spec, dict) or spec.get("model") == "theory":
        return spec
    spec = dict(spec)
    solver = dict(spec.get("solver") or {})
    solver["max_steps_per_stage"] = min(solver.get("max_steps_per_stage", MAX_STEPS), MAX_STEPS)
    spec["solver"] = solver
    return spec


_cancel_job = None


def _job_to_cancel():
    """The id of the job the cancel cases stop, queued on first use; None while the queue is full."""
    global _cancel_job
    if _cancel_job is None:
        spec = {"name": "schemathesis: a job to cancel", "model": "dem", "sample": {"particles": 20}}
        request = urllib.request.Request(
            URL + "/api/jobs",
            data=json.dumps(spec).encode(),
            headers={"Content-Type": "application/json", "Authorization": "Bearer " + TOKEN},
        )
        try:
            with urllib.request.urlopen(request, timeout=10) as response:
                _cancel_job = json.load(response)["id"]
        except urllib.error.HTTPError as error:
            if error.code != 503:
                raise
    return _cancel_job


@schemathesis.hook
def map_case(ctx, case):
    if case.meta is None or case.meta.generation.mode != GenerationMode.POSITIVE:
        return case
    label = case.operation.label
    if label == "POST /api/jobs":
        case.body = _short(case.body)
    elif label == "POST /api/sweeps" and isinstance(case.body, dict):
        case.body = {**case.body, "base": _short(case.body.get("base", {}))}
    elif label == "POST /api/jobs/{id}/cancel" and case.meta.phase.name != TestPhase.STATEFUL:
        job = _job_to_cancel()
        if job is not None:
            case.path_parameters = {**(case.path_parameters or {}), "id": job}
    elif label == "GET /api/predict" and case.query and str(case.query.get("refine")).lower() == "true":
        case.query = {**case.query, "solver.max_steps_per_stage": MAX_STEPS}
    return case
