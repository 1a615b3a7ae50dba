"""Tests of mrcr_ompl.execution."""
