from bilateral.cli import entry

entry()
