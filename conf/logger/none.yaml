# No experiment logger: metrics only on the console and in the run folder.
{}
