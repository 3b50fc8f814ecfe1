"""The layout of SCOTS v0.2's ``.scs`` files, written once: the arrays of SCOTS's
``TransitionFunction`` and their text (read by ``scots::read_from_file``).

A transition function of N states, M inputs and T transitions (pre, input, post) is four
arrays: ``NO_PRE[k M + j]`` the pre states of post state k under input j, ``NO_POST[i M +
j]`` the posts of state i under input j, ``PRE_PTR[k M + j]`` where k's pre states under j
start in ``PRE`` (the running sum of ``NO_PRE``), and ``PRE`` the pre states grouped by
(post, input) and ascending within a group.  The file is ``#SCOTS:v0.2``,
``#TYPE:TRANSITIONFUNCTION``, the members ``NO_STATES``, ``NO_INPUTS``, ``NO_TRANS`` and the
four arrays, each ``#ARRAY:NAME``, ``#BEGIN:length``, one value a line, ``#END``.

Used by :mod:`symabs.synthesis.scs_game` (robust games) and :mod:`symabs.apps.export`
(the per-agent transition systems, which stream their arrays in blocks).

Examples
--------
>>> import io
>>> import numpy as np
>>> pre, inp, post = np.array([0, 0, 1]), np.array([0, 1, 0]), np.array([1, 2, 2])
>>> arrays = scots_arrays(pre, inp, post, 3, 2)
>>> arrays["NO_PRE"].tolist(), arrays["NO_POST"].tolist(), arrays["PRE"].tolist()
([0, 0, 1, 0, 1, 1], [1, 1, 1, 0, 0, 0], [0, 1, 0])
>>> arrays["PRE_PTR"].tolist()
[0, 0, 0, 1, 1, 2]
>>> fh = io.BytesIO()
>>> write_transition_function(fh, 3, 2, transition_parts(arrays), plain_lines)
>>> fh.getvalue().decode().splitlines()[:8]
['#SCOTS:v0.2', '#TYPE:TRANSITIONFUNCTION', '#MEMBER:NO_STATES', '3', '#MEMBER:NO_INPUTS', '2', \
'#MEMBER:NO_TRANS', '3']
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import BinaryIO

import numpy as np

__all__ = [
    "SCOTS_VERSION",
    "TRANSITION_ARRAYS",
    "scots_arrays",
    "pre_pointers",
    "transition_parts",
    "scs_lines",
    "plain_lines",
    "write_transition_function",
]

#: The first line of every SCOTS v0.2 file.
SCOTS_VERSION = "#SCOTS:v0.2"
#: The arrays of a ``#TYPE:TRANSITIONFUNCTION`` file, in their order.
TRANSITION_ARRAYS = ("NO_PRE", "NO_POST", "PRE_PTR", "PRE")


def pre_pointers(no_pre: np.ndarray) -> np.ndarray:
    """``PRE_PTR``: where each (post, input)'s pre states start in ``PRE``."""
    return np.concatenate([[0], np.cumsum(no_pre)[:-1]]).astype(np.int64)


def scots_arrays(
    pre: np.ndarray, inp: np.ndarray, post: np.ndarray, N: int, M: int
) -> dict[str, np.ndarray]:
    """NO_PRE, NO_POST, PRE_PTR, PRE of SCOTS's TransitionFunction (index k * M + j) from
    the transitions (pre, inp, post) of N states and M inputs (module docstring)."""
    order = np.lexsort((pre, post * M + inp))
    no_pre = np.bincount(post * M + inp, minlength=N * M)
    no_post = np.bincount(pre * M + inp, minlength=N * M)
    return {
        "NO_PRE": no_pre,
        "NO_POST": no_post,
        "PRE_PTR": pre_pointers(no_pre),
        "PRE": pre[order],
    }


def transition_parts(arrays: Mapping[str, np.ndarray]) -> dict[str, Sequence[np.ndarray]]:
    """The arrays as :func:`write_transition_function` takes them (each one part)."""
    return {name: [arrays[name]] for name in TRANSITION_ARRAYS}


def scs_lines(kind: str, name: str, values: Sequence[object]) -> list[str]:
    """The lines of one ``#VECTOR`` / ``#ARRAY`` member: header, ``#BEGIN:n``, values, ``#END``."""
    return [f"#{kind}:{name}", f"#BEGIN:{len(values)}", *map(str, values), "#END"]


def plain_lines(values: np.ndarray) -> Iterator[bytes]:
    """Integers as decimal text, one a line (a simple encoder for small files)."""
    if len(values):
        yield ("\n".join(map(str, np.asarray(values).tolist())) + "\n").encode()


def write_transition_function(
    fh: BinaryIO,
    N: int,
    M: int,
    arrays: Mapping[str, Sequence[np.ndarray]],
    encode: Callable[[np.ndarray], Iterable[bytes]],
) -> None:
    """Write a ``#TYPE:TRANSITIONFUNCTION`` file: ``arrays`` the four
    :data:`TRANSITION_ARRAYS` by name, each given in parts (written one after the other);
    ``encode`` turns a part into its lines (e.g. :func:`plain_lines`, or a streaming encoder
    that also reports progress).  NO_TRANS is the length of ``PRE``."""
    T = sum(len(x) for x in arrays["PRE"])
    head = [SCOTS_VERSION, "#TYPE:TRANSITIONFUNCTION"]
    for member, v in (("NO_STATES", N), ("NO_INPUTS", M), ("NO_TRANS", T)):
        head += [f"#MEMBER:{member}", str(v)]
    fh.write(("\n".join(head) + "\n").encode())
    for name in TRANSITION_ARRAYS:
        parts = arrays[name]
        fh.write(f"#ARRAY:{name}\n#BEGIN:{sum(len(x) for x in parts)}\n".encode())
        for part in parts:
            for text in encode(part):
                fh.write(text)
        fh.write(b"#END\n")
