"""Write models/office5/stiffness.csv: the condensed plan stiffness of the office5 model
(drakeiso.validation.layouts.plan_stiffness; frames, storey stiffnesses and units in the
header of office5.yaml).

    .venv/bin/python models/office5/make_stiffness.py
"""
from drakeiso.validation.layouts import write_office5_stiffness

if __name__ == "__main__":
    print(write_office5_stiffness())
