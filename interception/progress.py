"""Progress bars on stderr for commands that run many episodes: ``tqdm``'s.

Shown only when stderr is a terminal (a run through a pipe or into a log
stays clean) and not asked to be quiet (``--quiet``).
"""

import sys

from tqdm import tqdm


class Bar(tqdm):
    """``Bar(total, label)``; call ``update(n)`` after each item, ``close()`` at the end.

    ``enabled=False`` (``--quiet``) turns it off; it is off anyway when
    ``stream`` (stderr by default) is not a terminal. Redraws at most ten
    times a second.
    """

    def __init__(self, total, label="", stream=None, enabled=True):
        super().__init__(total=max(int(total), 0), desc=label, file=stream or sys.stderr,
                         disable=None if enabled else True, mininterval=0.1, dynamic_ncols=True, leave=True)
