"""Helpers shared by the tests (one home each): paths, oracles, scene builders."""
