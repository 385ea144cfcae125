from heaparchive._cli.app import main

main()
