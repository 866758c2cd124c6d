from .cli import main
from .exit import end

end(main())
