"""Tests of mrcr_ompl.timing."""
