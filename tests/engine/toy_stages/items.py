from egomine.engine.outcome import ok
from tests.engine.toy_stages import CALLS

NAME = "items"
VERSION = 1
SCOPE = "dataset"
INPUTS = ()
PARAMS = {"n": 4}


def run(ctx):
    CALLS.append((NAME, "__dataset__"))
    return ok({"items": [{"id": f"it{i}", "value": i} for i in range(ctx.params.n)]})
