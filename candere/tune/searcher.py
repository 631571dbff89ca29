"""A Tune searcher that hands out an explicit list of trial configs, in order, each once.

Tune's grid search crosses independent axes; a figure grid is a union of panels and not a
product, so the trials are listed instead. The searcher's only state is how many configs it
has handed out; Tune saves it with the experiment state, so a resumed experiment neither
repeats nor skips a trial.
"""

from __future__ import annotations

import copy
import pickle
import posixpath

import pyarrow.fs as pafs
from ray.tune.search import Searcher


class TrialListSearcher(Searcher):
    """Suggest ``trials[0]``, ``trials[1]``, ...; then :data:`Searcher.FINISHED`.

    Args:
        trials: flat Tune configs, one per trial.
    """

    def __init__(self, trials: list[dict]):
        super().__init__()
        self.trials = [copy.deepcopy(t) for t in trials]
        self.next_index = 0

    def suggest(self, trial_id: str) -> dict | str:
        """The next config, or ``FINISHED`` once all were handed out."""
        if self.next_index >= len(self.trials):
            return Searcher.FINISHED
        config = copy.deepcopy(self.trials[self.next_index])
        self.next_index += 1
        return config

    def on_trial_complete(self, trial_id: str, result: dict | None = None,
                          error: bool = False) -> None:
        """Nothing to learn from a result: the list is fixed."""

    def get_state(self) -> dict:
        """The list and the position in it."""
        return {"trials": self.trials, "next_index": self.next_index}

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned."""
        self.trials = state["trials"]
        self.next_index = state["next_index"]

    def save(self, checkpoint_path: str) -> None:
        """Pickle the state to ``checkpoint_path`` (Tune calls this with the experiment state)."""
        with open(checkpoint_path, "wb") as handle:
            pickle.dump(self.get_state(), handle)

    def restore(self, checkpoint_path: str) -> None:
        """Load a state written by :meth:`save`."""
        with open(checkpoint_path, "rb") as handle:
            self.set_state(pickle.load(handle))


def repair_state(fs: pafs.FileSystem, folder: str, trials: list[dict], handed_out: int) -> str | None:
    """Rewrite the newest ``searcher-state-*.pkl`` in ``folder`` (a pyarrow filesystem path)
    if it cannot be unpickled (a kill of the driver while Tune wrote it leaves it empty or
    cut short), as the state of a searcher that handed out the first ``handed_out`` of
    ``trials``: the trials the readable experiment state lists, since this searcher hands
    them out in order. Returns the repaired file's path, or ``None`` if none needed it."""
    infos = fs.get_file_info(pafs.FileSelector(folder, allow_not_found=True))
    states = sorted(i.path for i in infos if posixpath.basename(i.path).startswith("searcher-state-")
                    and i.path.endswith(".pkl"))
    if not states:
        return None
    with fs.open_input_stream(states[-1]) as stream:
        data = stream.read()
    try:
        pickle.loads(data)
        return None
    except (EOFError, pickle.UnpicklingError, AttributeError, ValueError, IndexError):
        pass
    state = {"trials": [copy.deepcopy(t) for t in trials], "next_index": min(handed_out, len(trials))}
    with fs.open_output_stream(states[-1]) as stream:
        stream.write(pickle.dumps(state))
    return states[-1]
