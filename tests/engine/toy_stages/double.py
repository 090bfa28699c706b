from egomine.engine.outcome import ok, skip
from tests.engine.toy_stages import BROKEN, CALLS

NAME = "double"
VERSION = 1
INPUTS = ()
PARAMS = {"factor": 2, "skip_value": -1, "fail_value": -1}


def run(ctx):
    CALLS.append((NAME, ctx.item.id))
    v = ctx.item.data["value"]
    if v == ctx.params.fail_value or ctx.item.id in BROKEN:
        raise RuntimeError("boom")
    if v == ctx.params.skip_value:
        return skip("value_rejected", value=v)
    return ok({"value": v * ctx.params.factor}, {"raw": bytes([v]) * 10}, value=v)
