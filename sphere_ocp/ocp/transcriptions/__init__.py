"""The transcriptions of the collocation into an NLP: lifted and condensed."""
