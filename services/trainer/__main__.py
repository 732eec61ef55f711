"""``python -m services.trainer``: the trainer process."""

from services.trainer.trainer import main

if __name__ == "__main__":
    raise SystemExit(main())
