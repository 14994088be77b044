"""Pictures of the arm: OpenGL selection (:mod:`.gl`), the scene (:mod:`.scene`), the side panel
(:mod:`.overlay`), render presets (:mod:`.presets`), off-screen videos (:mod:`.render`), the
interactive viewer (:mod:`.viewer`) and the paper's figures (:mod:`.figures`). Reads run
directories; imports the learner only to roll a checkpoint's policy out."""
