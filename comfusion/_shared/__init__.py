"""Small helpers every part of comfusion uses: constants, array runs and gap filling, numpy signal primitives, atomic files."""  # noqa: E501
