"""The model: the paper's equations (π_per, π_tar), its parameters and readings, materials and scenarios.

Pure, jit-able functions and pytrees; nothing here does IO beyond loading a table or scenario file.
"""
