"""Generated scenes with known ground truth: the audio-visual 360° clip of ``avsm demo``
(:mod:`.av_scene`), the still image of ``avsm demo --image`` (:mod:`.still_scene`) and the scenes
of the proposal benchmark (:mod:`.proposal_scenes`)."""
