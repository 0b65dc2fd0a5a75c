"""Scoring: episodes under the protocol, run by one runner, summarised, put on a leaderboard."""
