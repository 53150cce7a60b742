"""Task functions for ``test_batch``'s worker-crash test; kept tiny so spawned workers start fast."""

import os
import time


def crashy(task):
    """Kill the worker process for one input, like a segfaulting decoder; succeed otherwise."""
    if "bad" in task["input"]:
        os._exit(3)
    time.sleep(0.05)
    return {"ok": True, "result": {"input": task["input"]}, "pid": os.getpid()}
