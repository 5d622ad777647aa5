from utsd.cli import main

main()
