"""`python -m museum_lab [overrides] [-m]`"""

from museum_lab.app import cli

if __name__ == "__main__":
    cli()
