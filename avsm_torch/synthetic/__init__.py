"""Generated scenes with known ground truth: the audio-visual 360° clip of ``avsm demo``
(:mod:`.av_scene`) and the still image of ``avsm demo --image`` (:mod:`.still_scene`)."""
