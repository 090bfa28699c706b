from egomine.engine.outcome import ok
from tests.engine.toy_stages import CALLS

NAME = "side"
VERSION = 1
INPUTS = ()
PARAMS = {"label": "a"}


def run(ctx):
    CALLS.append((NAME, ctx.item.id))
    return ok({"label": ctx.params.label})
