"""Code for a fresh interpreter that refuses to import scipy and filterpy: what runs after it
proves it needs neither (numba imports scipy when it finds it, so their absence from
``sys.modules`` proves nothing)."""

WITHOUT_SCIPY = ("import sys\n"
                 "class Refuse:\n"
                 "    def find_spec(self, name, path=None, target=None):\n"
                 "        if name.split('.')[0] in ('scipy', 'filterpy'):\n"
                 "            raise ImportError(f'no {name} here')\n"
                 "sys.meta_path.insert(0, Refuse())\n")
