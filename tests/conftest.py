"""Session-wide test set-up: after collection, freeze what the imports made, as every
service's entry does (comanip.services.runtime.entry.freeze_imports).

Some tests run the services as threads of this process. Unfrozen, a full garbage collection
here walks every module the whole suite imported and stops all those threads at once: measured
over one whole run, 17 of 21 full collections took over 50 ms and the longest 252 ms, past the
0.1 s that latches a lost input (a fresh-clone run failed so). Frozen after collection, the
longest of the full collections during the tests was 57 ms."""

from __future__ import annotations

import pytest
from comanip.services.runtime.entry import freeze_imports


def pytest_collection_finish(session: pytest.Session) -> None:
    del session
    freeze_imports()
