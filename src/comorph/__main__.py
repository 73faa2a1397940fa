from comorph.cli import app

app(prog_name="comorph")
