"""Pictures of the arm, one job per module: the OpenGL backend (:mod:`.gl`), the scene
(:mod:`.scene`), the side panel (:mod:`.overlay`), render presets (:mod:`.presets`), what a
video shows (:mod:`.sources`), drawing motions into frames (:mod:`.render`), encoding them
(:mod:`.video`), the ``python -m ptl_mj.render`` command line (:mod:`.render_cli`), the
interactive viewer (:mod:`.viewer`) and the paper's figures (:mod:`.figures`). Reads run
directories; imports the learner only to roll a checkpoint's policy out."""
