"""Tests of policies.act_cnn."""
