from mapg_robot.cli.main import main

main()
