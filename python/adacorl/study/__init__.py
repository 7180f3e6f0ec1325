"""Studies with people (thesis Sec. 5.6.4, 6.11): a person plays the human in a browser
while the robot plans live. The study file (:mod:`.studyfile`), the server that owns the
state (:mod:`.server`), the database (:mod:`.db`), export and analysis (:mod:`.export`,
:mod:`.analyze`), and where the planners run (:mod:`.pool`). See docs/study.md."""

from .assign import balanced_latin_square, least_filled
from .studyfile import TABLE_5_3, Condition, Item, Study, load_study, parse_study

__all__ = ["Study", "Condition", "Item", "TABLE_5_3", "load_study", "parse_study",
           "balanced_latin_square", "least_filled"]
