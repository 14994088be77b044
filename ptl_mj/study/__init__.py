"""The study of when PTL helps (issue "When does PTL help?"): measurements of learned controllers
(:mod:`.analysis`) and the study's tables and figures (:mod:`.report`). The sweeps themselves are
experiment configs in ``train/study/`` run by ``python -m ptl_mj.train``."""
