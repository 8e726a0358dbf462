"""Validation: findings as data, the RP check registry, file runs and the UsdValidation glue."""
