"""The bilateral Brown-type CPG: closed-form solution, batch evaluation, references."""
