"""Controllers that do not learn: computed muscle control (:mod:`.cmc`, the model-based
reference) and a hand-made open-loop reach (:mod:`.open_loop`). Built on :mod:`ptl_mj.suite`."""
