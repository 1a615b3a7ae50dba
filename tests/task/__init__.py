"""Tests of mrcr_ompl.task."""
