from egomine.engine.outcome import ok
from tests.engine.toy_stages import CALLS

NAME = "total"
VERSION = 1
INPUTS = ("double",)
PARAMS = {"offset": 0}


def run(ctx):
    CALLS.append((NAME, ctx.item.id))
    return ok({"value": ctx.inputs["double"].data["value"] + ctx.params.offset})
