"""Reading and writing scenes in other codes' formats."""
