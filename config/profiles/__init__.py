"""Learner profiles: quick, default, paper."""
