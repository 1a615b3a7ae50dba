"""Tests of mrcr_ompl.oracle."""
