from draco_cli.cli.app import run

run()
