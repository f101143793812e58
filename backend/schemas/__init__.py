"""Pydantic schemas of the API, one naming family per entity (Base/Create/Update/Public/sPublic)."""
